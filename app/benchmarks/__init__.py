"""The benchmark studies of `quadprobe bench --study NAME`.

`accuracy` (the default): every method's error against its run time, the stiff-case table,
scaling and leave-out ratios; its modules are `catalogue` (methods, scenes, columns), `errors`,
`measure`, `studies`, `machine`, `plots`, `report`, with the tessellated-mesh baseline
(`mesh`) and the named surfaces and stiff cases (`cases`). `reference`: the NumPy renderer's
cost. `session`: a session's frame, preparation and memory costs. `validation`: validation at
the input limits. `startup`: what starting a command costs. Each writes its files under
`--out`.
"""
