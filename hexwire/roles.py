"""The roles of a secure deployment (`hexwire keys`), in one table: what each role may do through
the edge's zenoh access control, and which `source` a command may claim on each key there.

The edge's zenoh session is the router every other process connects to as a client, so every
message crosses its access control. Subjects are certificate common names (one per issued
certificate); a role is a set of rules (flow, message types, key expressions under hex/<r>/).
ingress: from that client into the edge; egress: from the edge out to that client."""

from __future__ import annotations

ROLES = ("operator", "observer", "brain", "sim")

# seeing hex/<r>/**: subscribing (and to liveliness), getting the samples and the tokens
_SEE = [("ingress", ("declare_subscriber", "declare_liveliness_subscriber", "liveliness_query"), ("**",)),
        ("egress", ("put", "delete", "liveliness_token"), ("**",))]


def _writer(keys: tuple[str, ...]) -> list:
    """Putting on `keys`: the put itself, and the edge telling the client of the subscribers under
    hex/<r>/ (a client's publisher sends only when zenoh knows of a matching subscriber, and the
    access control passes a declaration only if a rule's key expression includes all of its key
    expression: a subscriber of hex/<r>/** is declared to a writer of sim/truth only through a rule
    on hex/<r>/**)."""
    return [("ingress", ("put",), keys), ("egress", ("declare_subscriber",), ("**",))]


RIGHTS: dict[str, list] = {
    # every hex/<r>/** sample and token, nothing else
    "observer": _SEE,
    # the console, button, stop, tune: drive, switch mode, Stop, read and change the gains
    "operator": _SEE + _writer(("cmd/*", "mode/set", "params/brain")) + [
        ("ingress", ("query",), ("params/brain",)),
        ("egress", ("declare_queryable", "reply"), ("params/brain",)),
        ("ingress", ("liveliness_token",), ("alive/console/*", "alive/recorder/*", "alive/run/*")),
    ],
    # walk commands, the Stop, its own outputs and the gains' queryable
    "brain": _SEE + _writer(("cmd/walk", "cmd/stop", "brain/*")) + [
        ("ingress", ("declare_queryable", "reply"), ("params/brain",)),
        ("egress", ("query", "put"), ("params/brain",)),
        ("ingress", ("liveliness_token",), ("alive/brain/*",)),
    ],
    # the simulator's true pose (a simulated robot with the secure config: tests, demos)
    "sim": _SEE + _writer(("sim/truth",)),
}

# the `source` values each role's programs put in their commands
ROLE_SOURCES = {"operator": ("console", "button", "cli"), "brain": ("brain",)}
# who may put each of the edge's input keys under the secure config
PUTTERS = {"cmd_walk": ("operator", "brain"), "cmd_neutral": ("operator",), "cmd_servo_speed": ("operator",),
           "mode_set": ("operator",), "cmd_stop": ("operator", "brain")}


def allowed_sources(name: str) -> frozenset[str]:
    """The sources a command on key-table name `name` may claim under the secure config: those of
    the roles allowed to put it. Anything else is a lie the edge refuses (reason source_role)."""
    return frozenset(s for role in PUTTERS.get(name, ()) for s in ROLE_SOURCES[role])
