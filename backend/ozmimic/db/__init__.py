"""Database plumbing: declarative base, engine factory, the request session."""

from ozmimic.db.base import Base, utcnow
from ozmimic.db.engine import make_engine, make_sessionmaker

__all__ = ["Base", "make_engine", "make_sessionmaker", "utcnow"]
