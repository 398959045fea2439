"""Benchmark studies beside the accuracy study of `quadprobe.bench`, run by `quadprobe bench
--study NAME`: the reference renderer's cost (`reference`), a session's frame, preparation and
memory costs (`session`), and validation at the input limits (`validation`). Each writes
`<out>/<name>.md` and returns its text.
"""
