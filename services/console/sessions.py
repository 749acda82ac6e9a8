"""Who may use the page: users with a role and a password, and sessions that expire.

The users file has one ``name:role:salt:key`` line per user, the key being the password's
scrypt hash (hex). :func:`make_users` writes one with an ``operator`` and a ``viewer``, each
with a random password in a file of its own beside it (readable by the owner only).
:class:`Sessions` never reads the clock: logins and checks take ``now`` [s, monotonic].
"""

from __future__ import annotations

import hashlib
import hmac
import os
import secrets
from dataclasses import dataclass
from pathlib import Path

from .controls import ROLES
from .errors import ConsoleError, LoginError

SESSION_S = 8 * 3600.0
"""A session lasts this long after its login [s], unless the console is told otherwise."""
_SCRYPT = {"n": 2**14, "r": 8, "p": 1, "dklen": 32}


@dataclass(frozen=True)
class User:
    """One user of the page.

    Attributes:
        name: Login name.
        role: ``operator`` or ``viewer``.
        salt: The hash's salt.
        key: scrypt of the password.
    """

    name: str
    role: str
    salt: bytes
    key: bytes

    def accepts(self, password: str) -> bool:
        """Whether ``password`` is this user's (compared in constant time)."""
        key = hashlib.scrypt(password.encode(), salt=self.salt, **_SCRYPT)
        return hmac.compare_digest(key, self.key)


def user_line(name: str, role: str, password: str) -> str:
    """The users file's line for ``name``."""
    salt = os.urandom(16)
    key = hashlib.scrypt(password.encode(), salt=salt, **_SCRYPT)
    return f"{name}:{role}:{salt.hex()}:{key.hex()}\n"


def password_file(users: Path, name: str) -> Path:
    """Where :func:`make_users` keeps ``name``'s password."""
    return users.with_name(f"{users.stem}.{name}.password")


def make_users(path: Path) -> None:
    """Writes a users file with an ``operator`` and a ``viewer`` of random passwords."""
    path.parent.mkdir(parents=True, exist_ok=True)
    lines = []
    for role in ROLES:
        password = secrets.token_urlsafe(12)
        secret = password_file(path, role)
        secret.write_text(password + "\n")
        secret.chmod(0o600)
        lines.append(user_line(role, role, password))
    path.write_text("".join(lines))
    path.chmod(0o600)


def load_users(path: Path) -> dict[str, User]:
    """The users of ``path``; raises ConsoleError naming the file and line of a bad one."""
    try:
        text = path.read_text()
    except OSError as error:
        raise ConsoleError(f"{path}: cannot read the users file: {error.strerror}") from None
    users = {}
    for number, line in enumerate(text.splitlines(), 1):
        if not line.strip() or line.startswith("#"):
            continue
        parts = line.strip().split(":")
        try:
            name, role, salt, key = parts
            user = User(name, role, bytes.fromhex(salt), bytes.fromhex(key))
        except ValueError:
            raise ConsoleError(f"{path}:{number}: expected name:role:salt:key") from None
        if role not in ROLES or not name:
            raise ConsoleError(f"{path}:{number}: role {role!r}: expected one of {ROLES}")
        users[name] = user
    if not users:
        raise ConsoleError(f"{path}: no users")
    return users


@dataclass
class Login:
    """A logged-in user until ``expires`` [s, monotonic]."""

    user: str
    role: str
    expires: float


class Sessions:
    """Logins and their sessions.

    Args:
        users: Who may log in.
        lifetime_s: How long a session lasts after its login [s].
    """

    def __init__(self, users: dict[str, User], lifetime_s: float = SESSION_S) -> None:
        self.users = users
        self.lifetime_s = lifetime_s
        self._sessions: dict[str, Login] = {}

    def login(self, name: str, password: str, now: float) -> tuple[str, Login]:
        """A new session's token; raises LoginError for an unknown user or a wrong password
        (the same message for both)."""
        user = self.users.get(name)
        if user is None or not user.accepts(password):
            raise LoginError("wrong user name or password")
        self._drop_expired(now)
        token = secrets.token_urlsafe(32)
        session = self._sessions[token] = Login(user.name, user.role, now + self.lifetime_s)
        return token, session

    def check(self, token: str | None, now: float) -> Login:
        """The session of ``token``; raises LoginError when there is none or it expired."""
        session = self._sessions.get(token or "")
        if session is None:
            raise LoginError("not logged in")
        if now >= session.expires:
            del self._sessions[token or ""]
            raise LoginError("the session expired: log in again")
        return session

    def logout(self, token: str | None) -> None:
        self._sessions.pop(token or "", None)

    def _drop_expired(self, now: float) -> None:
        for token in [t for t, s in self._sessions.items() if now >= s.expires]:
            del self._sessions[token]
