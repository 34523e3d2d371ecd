"""The learner's status: counters and rates (`tracker`), progress trends (`trends`), the document (`document`).

`learner.service.status.http` serves the document over HTTP; docs/status-schema.md describes it.
"""
