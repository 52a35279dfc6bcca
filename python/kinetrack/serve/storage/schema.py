"""The service's tables (SQLAlchemy Core), portable across SQLite and PostgreSQL. Times are
unix seconds (float, UTC); JSON payloads are text columns holding canonical JSON, so every
backend stores them alike. Raw chunk bytes live in files (`serve.rawlog`); `chunks` indexes them."""

from __future__ import annotations

from sqlalchemy import (
    BigInteger,
    Boolean,
    Column,
    Float,
    ForeignKey,
    Index,
    Integer,
    LargeBinary,
    MetaData,
    String,
    Table,
    Text,
    UniqueConstraint,
)

metadata = MetaData()

schema_version = Table(
    "schema_version",
    metadata,
    Column("version", Integer, primary_key=True),
    Column("name", String(200), nullable=False),
    Column("applied_at", Float, nullable=False),
)

users = Table(
    "users",
    metadata,
    Column("username", String(64), primary_key=True),
    Column("display_name", String(200), nullable=False, default=""),
    Column("role", String(16), nullable=False),
    Column("password_hash", String(200), nullable=False),
    Column("disabled", Boolean, nullable=False, default=False),
    Column("created_at", Float, nullable=False),
)

auth_tokens = Table(
    "auth_tokens",
    metadata,
    Column("token_hash", String(64), primary_key=True),
    Column("username", String(64), ForeignKey("users.username"), nullable=False),
    Column("created_at", Float, nullable=False),
    Column("expires_at", Float, nullable=False),
    Column("revoked", Boolean, nullable=False, default=False),
)

patients = Table(
    "patients",
    metadata,
    Column("id", String(64), primary_key=True),
    Column("name", String(200), nullable=False),
    Column("tz", String(64), nullable=False, default="UTC"),
    Column("placement", String(32), nullable=False, default="lower_back"),
    Column("profile", String(100), nullable=False, default="thesis-nelson2005"),
    Column("notes", Text, nullable=False, default=""),
    Column("created_at", Float, nullable=False),
)

assignments = Table(
    "assignments",
    metadata,
    Column("patient_id", String(64), ForeignKey("patients.id"), primary_key=True),
    Column("username", String(64), ForeignKey("users.username"), primary_key=True),
)

devices = Table(
    "devices",
    metadata,
    Column("id", String(64), primary_key=True),
    Column("patient_id", String(64), ForeignKey("patients.id"), nullable=False),
    Column("label", String(200), nullable=False, default=""),
    Column("token_hash", String(64), unique=True, nullable=True),
    Column("revoked", Boolean, nullable=False, default=False),
    Column("created_at", Float, nullable=False),
    Column("last_seen_at", Float, nullable=True),
    Column("last_heartbeat_at", Float, nullable=True),
    Column("heartbeat", Text, nullable=False, default="{}"),
)

streams = Table(
    "streams",
    metadata,
    Column("device_id", String(64), ForeignKey("devices.id"), primary_key=True),
    Column("stream", String(100), primary_key=True),
    Column("patient_id", String(64), nullable=False),
    Column("start_utc", Float, nullable=True),
    Column("profile", String(100), nullable=False),
    Column("placement", String(32), nullable=False),
    Column("ack_seq", Integer, nullable=False, default=-1),
    Column("next_offset", BigInteger, nullable=False, default=0),
    Column("max_seq", Integer, nullable=False, default=-1),
    Column("last_chunk_at", Float, nullable=True),
    Column("created_at", Float, nullable=False),
)

chunks = Table(
    "chunks",
    metadata,
    Column("device_id", String(64), primary_key=True),
    Column("stream", String(100), primary_key=True),
    Column("seq", Integer, primary_key=True),
    Column("byte_offset", BigInteger, nullable=False),
    Column("length", Integer, nullable=False),
    Column("sha256", String(64), nullable=False),
    Column("segment", Integer, nullable=False),
    Column("position", BigInteger, nullable=False),
    Column("received_at", Float, nullable=False),
)

gaps = Table(
    "gaps",
    metadata,
    Column("id", Integer, primary_key=True, autoincrement=True),
    Column("device_id", String(64), nullable=False),
    Column("stream", String(100), nullable=False),
    Column("from_seq", Integer, nullable=False),
    Column("to_seq", Integer, nullable=False),
    Column("detected_at", Float, nullable=False),
    Column("filled_at", Float, nullable=True),
)

checkpoints = Table(
    "checkpoints",
    metadata,
    Column("device_id", String(64), primary_key=True),
    Column("stream", String(100), primary_key=True),
    Column("seq", Integer, nullable=False),
    Column("state", LargeBinary, nullable=False),
    Column("updated_at", Float, nullable=False),
)

epochs = Table(
    "epochs",
    metadata,
    Column("patient_id", String(64), primary_key=True),
    Column("kind", String(32), primary_key=True),
    Column("time_utc", Float, primary_key=True),
    Column("device_id", String(64), nullable=False),
    Column("time_s", Float, nullable=False),
    Column("epoch_s", Float, nullable=False),
    Column("data", Text, nullable=False),
)

events = Table(
    "events",
    metadata,
    Column("id", Integer, primary_key=True, autoincrement=True),
    Column("patient_id", String(64), nullable=False),
    Column("device_id", String(64), nullable=False),
    Column("kind", String(32), nullable=False),
    Column("time_utc", Float, nullable=False),
    Column("time_s", Float, nullable=False),
    Column("data", Text, nullable=False),
    UniqueConstraint("patient_id", "kind", "time_utc", name="uq_events_key"),
)

days = Table(
    "days",
    metadata,
    Column("patient_id", String(64), primary_key=True),
    Column("day", String(10), primary_key=True),
    Column("data", Text, nullable=False),
    Column("updated_at", Float, nullable=False),
)

completeness = Table(
    "completeness",
    metadata,
    Column("patient_id", String(64), primary_key=True),
    Column("day", String(10), primary_key=True),
    Column("received_s", Float, nullable=False),
)

alerts = Table(
    "alerts",
    metadata,
    Column("id", Integer, primary_key=True, autoincrement=True),
    Column("patient_id", String(64), nullable=False),
    Column("device_id", String(64), nullable=True),
    Column("rule", String(64), nullable=False),
    Column("severity", String(16), nullable=False),
    Column("message", Text, nullable=False),
    Column("event_time", Float, nullable=False),
    Column("time_s", Float, nullable=True),
    Column("raised_at", Float, nullable=False),
    Column("late", Boolean, nullable=False),
    Column("state", String(16), nullable=False),
    Column("snoozed_until", Float, nullable=True),
    Column("escalated_at", Float, nullable=True),
    Column("acknowledged_by", String(64), nullable=True),
    Column("acknowledged_at", Float, nullable=True),
    Column("resolved_by", String(64), nullable=True),
    Column("resolved_at", Float, nullable=True),
    Column("data", Text, nullable=False),
    # The idempotency key: one alert per patient, rule and event time, however often raised.
    UniqueConstraint("patient_id", "rule", "event_time", name="uq_alerts_key"),
)

alert_history = Table(
    "alert_history",
    metadata,
    Column("id", Integer, primary_key=True, autoincrement=True),
    Column("alert_id", Integer, ForeignKey("alerts.id"), nullable=False),
    Column("at", Float, nullable=False),
    Column("by", String(64), nullable=False),
    Column("action", String(32), nullable=False),
    Column("note", Text, nullable=False, default=""),
)

webhooks = Table(
    "webhooks",
    metadata,
    Column("id", Integer, primary_key=True, autoincrement=True),
    Column("url", Text, nullable=False),
    Column("secret", String(200), nullable=False),
    Column("events", Text, nullable=False),
    Column("created_at", Float, nullable=False),
)

webhook_deliveries = Table(
    "webhook_deliveries",
    metadata,
    Column("id", Integer, primary_key=True, autoincrement=True),
    Column("webhook_id", Integer, nullable=False),
    Column("body", Text, nullable=False),
    Column("attempts", Integer, nullable=False, default=0),
    Column("next_at", Float, nullable=False),
    Column("delivered_at", Float, nullable=True),
    Column("last_status", String(200), nullable=True),
)

audit = Table(
    "audit",
    metadata,
    Column("id", Integer, primary_key=True, autoincrement=True),
    Column("at", Float, nullable=False),
    Column("actor", String(100), nullable=False),
    Column("action", String(64), nullable=False),
    Column("patient_id", String(64), nullable=True),
    Column("detail", Text, nullable=False),
    Column("prev_hash", String(64), nullable=False),
    Column("hash", String(64), nullable=False),
)

Index("ix_alerts_patient_time", alerts.c.patient_id, alerts.c.event_time)
Index("ix_alerts_state", alerts.c.state, alerts.c.severity)
Index("ix_events_patient_time", events.c.patient_id, events.c.time_utc)
Index("ix_audit_patient", audit.c.patient_id, audit.c.id)
Index("ix_deliveries_due", webhook_deliveries.c.delivered_at, webhook_deliveries.c.next_at)
Index("ix_devices_patient", devices.c.patient_id)
