"""The research workbench: browse, replay, annotate, evaluate, export and import dialogs.

Tables: `annotation_events` (append-only history of every review change), `dialog_tags`,
`dialog_notes`, and the `dialogs.excluded` flag that retraining honours.
"""
