"""The learner's status: counters and rates (`tracker`), progress trends (`trends`), the document (`document`)
and its HTTP routes (`http`: the dashboard, /status, /history, /metrics, /previews, /healthz).

docs/status-schema.md describes the document; physhsi/metric_keys.py names its metric fields.
"""
