"""Parameter sweeps.

Sweep files (:mod:`.spec`), a cell's study files (:mod:`.overrides`), the resumable runner
on any executor (:mod:`.runner`), the table and plots (:mod:`.table`).
"""
