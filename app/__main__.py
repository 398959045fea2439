from quadprobe.cli import main

raise SystemExit(main())
