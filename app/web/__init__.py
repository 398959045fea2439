"""The browser side of online sessions: the page's scripts (package data) and the browser the
tests and the bench drive (`quadprobe.web.browser`)."""
