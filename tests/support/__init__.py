"""Test helpers shared by the test tiers: fixtures, service options, process and deploy models.

Imported as `tests.support.<module>` (pytest puts the repository root on sys.path: pyproject `pythonpath`).
"""
