"""Who is asking: clinician passwords (argon2id), sign-in tokens with expiry (random, stored as
SHA-256), device tokens (stored as SHA-256, revocable), login rate limiting, and the chunk
signature check. Roles are ordered viewer < clinician < admin."""

from __future__ import annotations

import hashlib
import hmac
import secrets
import threading
import time
from collections import deque

from argon2 import PasswordHasher
from argon2.exceptions import InvalidHashError, VerificationError, VerifyMismatchError

ROLES = ("viewer", "clinician", "admin")
_hasher = PasswordHasher()  # argon2id with the library's current recommended parameters
# A hash to verify against when the user does not exist (same cost: no user enumeration by timing).
_DUMMY = _hasher.hash("not a password")


def hash_password(password: str) -> str:
    return _hasher.hash(password)


def verify_password(stored: str | None, password: str) -> bool:
    try:
        return _hasher.verify(stored or _DUMMY, password) and stored is not None
    except (VerifyMismatchError, VerificationError, InvalidHashError):
        return False


def new_token(prefix: str = "kt") -> tuple[str, str]:
    """(token, its SHA-256 hex): the token is shown once, only the hash is stored."""
    token = f"{prefix}_{secrets.token_urlsafe(32)}"
    return token, token_hash(token)


def token_hash(token: str) -> str:
    return hashlib.sha256(token.encode()).hexdigest()


def role_at_least(role: str, needed: str) -> bool:
    return ROLES.index(role) >= ROLES.index(needed)


def chunk_message(device_id: str, stream: str, seq: int, offset: int, sha256_hex: str, sent_at: str) -> bytes:
    return f"{device_id}\n{stream}\n{seq}\n{offset}\n{sha256_hex}\n{sent_at}".encode()


def sign_chunk(token: str, device_id: str, stream: str, seq: int, offset: int, sha256_hex: str, sent_at: str) -> str:
    """The gateway's signature: HMAC-SHA256 keyed by SHA-256(token), which the server stores."""
    key = hashlib.sha256(token.encode()).digest()
    return hmac.new(key, chunk_message(device_id, stream, seq, offset, sha256_hex, sent_at), hashlib.sha256).hexdigest()


def check_chunk_signature(stored_hash_hex: str, signature: str, message: bytes) -> bool:
    want = hmac.new(bytes.fromhex(stored_hash_hex), message, hashlib.sha256).hexdigest()
    return hmac.compare_digest(want, signature.lower())


class LoginLimiter:
    """At most `max_failures` failed sign-ins per key (username + client) in `window_s`."""

    def __init__(self, max_failures: int, window_s: float) -> None:
        self.max_failures, self.window_s = max_failures, window_s
        self._fails: dict[str, deque] = {}
        self._lock = threading.Lock()

    def retry_after(self, key: str) -> float:
        now = time.monotonic()
        with self._lock:
            q = self._fails.get(key)
            if not q:
                return 0.0
            while q and q[0] < now - self.window_s:
                q.popleft()
            if len(q) < self.max_failures:
                return 0.0
            return q[0] + self.window_s - now

    def failed(self, key: str) -> None:
        with self._lock:
            self._fails.setdefault(key, deque()).append(time.monotonic())
            if len(self._fails) > 100_000:  # bounded memory under a spray of names
                self._fails.clear()

    def succeeded(self, key: str) -> None:
        with self._lock:
            self._fails.pop(key, None)
