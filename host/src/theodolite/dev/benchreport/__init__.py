"""`make bench`: run every subsystem's benchmark command and put each figure it prints next
to its target and its anchor (the paper's, the thesis's, or a baseline from the same run) in
bench-out/REPORT.md and bench-out/report.json."""
