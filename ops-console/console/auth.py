"""Who may use the console: the tokens of a console served beyond loopback, as Jupyter does it.

Two tokens are made at start and printed as links: the operator's (`?token=...`: the page drives)
and the viewer's (read-only: the page watches, and every command endpoint refuses it). A link's
token becomes an HttpOnly, SameSite=Strict cookie and the server redirects to the same address
without it (the token leaves the address bar and the history); scripts may send
`Authorization: Bearer TOKEN` instead. Tokens are compared in constant time (hmac.compare_digest),
against both tokens every time, so the time taken says nothing about either."""

from __future__ import annotations

import hmac
import ipaddress
import re
import secrets
from http.cookies import CookieError, SimpleCookie

COOKIE = "hexwire_token"
TOKEN_BYTES = 32                 # secrets.token_urlsafe: 43 characters, 256 bits
_TOKEN = re.compile(r"[A-Za-z0-9_-]{20,100}")
OPERATOR, VIEWER, OPEN = "operator", "viewer", "open"   # OPEN: no tokens (served on loopback)
LOOPBACK_NAMES = ("localhost",)


def needs_tokens(host: str) -> bool:
    """A console served on anything but a loopback address asks for a token."""
    if host.lower() in LOOPBACK_NAMES:
        return False
    try:
        return not ipaddress.ip_address(host.strip("[]")).is_loopback
    except ValueError:  # a name (or the wildcard '' ): reachable from elsewhere as far as we know
        return True


class Tokens:
    """The operator's and the viewer's token; access(presented) -> OPERATOR, VIEWER or None."""

    def __init__(self, operator: str | None = None, viewer: str | None = None):
        self.operator = operator or secrets.token_urlsafe(TOKEN_BYTES)
        self.viewer = viewer or secrets.token_urlsafe(TOKEN_BYTES)
        if self.operator == self.viewer:
            raise ValueError("the operator's and the viewer's tokens must differ")

    def access(self, presented: str | None) -> str | None:
        if not presented or not _TOKEN.fullmatch(presented):
            return None
        got = presented.encode()
        is_operator = hmac.compare_digest(got, self.operator.encode())
        is_viewer = hmac.compare_digest(got, self.viewer.encode())  # always both: the same time either way
        return OPERATOR if is_operator else VIEWER if is_viewer else None


def cookie_token(cookie_headers: list[str]) -> str | None:
    """The hexwire_token cookie of a request's Cookie headers (None: none, or unreadable)."""
    for header in cookie_headers:
        jar = SimpleCookie()
        try:
            jar.load(header)
        except CookieError:
            continue
        if COOKIE in jar:
            return jar[COOKIE].value
    return None


def bearer_token(authorization: str | None) -> str | None:
    if authorization and authorization[:7].lower() == "bearer ":
        return authorization[7:].strip()
    return None


def set_cookie(token: str) -> str:
    """The Set-Cookie value for a token from a link (not readable by the page's scripts, never sent
    by another site's request)."""
    return f"{COOKIE}={token}; Path=/; HttpOnly; SameSite=Strict"


def redact(path: str) -> str:
    """A request path fit for a log: the value of any token= in it hidden."""
    return re.sub(r"(token=)[^&#]*", r"\1(hidden)", path)
