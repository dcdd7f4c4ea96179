"""Live events inside the service: the in-process bus (publish, subscribe, replay), the
long-poll waiters, and the PostgreSQL relay between replicas.

Publishers (the turn loop, the review service, the model registry) and the stream's HTTP
face (`ozmimic.events`, GET /api/v1/events) both sit above it; it imports no web area.
"""
