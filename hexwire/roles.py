"""The roles of a secure deployment (`hexwire keys`), in one table: what each role may do through
the edge's zenoh access control, and which `source` a command may claim on each key there.

The edge's zenoh session is the router every other process connects to as a client, so every
message crosses its access control. Subjects are certificate common names (one per issued
certificate); a role is a set of rules (flow, message types, key expressions under hex/<r>/).
ingress: from that client into the edge; egress: from the edge out to that client.

Zenoh does not tell a subscriber who put a sample, so the edge's config binds and marks it:
- each certificate comes with its own zenoh ids (`hexwire keys issue` writes the first into the
  client's config; ZID_SLOTS of them, so several processes may share one certificate), and each
  access-control subject is one certificate's common name AND its ids: a certificate has its
  rights only with its own ids, an id only with its certificate;
- the router overwrites, on ingress, the priority of every command (COMMAND_KEYS) from a role's
  ids with that role's ROLE_PRIORITY, before delivering it to the edge's own subscribers; the edge
  reads the role from `sample.priority` and refuses (and counts) what the role may not send."""

from __future__ import annotations

ROLES = ("operator", "observer", "brain", "sim", "recorder")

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


# the edge's input keys: every role may put them through zenoh (an observer's put reaches the edge,
# which refuses and counts it by role), the router marks each with its role's priority
COMMAND_KEYS = ("cmd/*", "mode/set")
# a recorder's files (`hexwire record --serve`, `hexwire record pull`: recordings/list, recordings/file)
RECORDINGS = "recordings/**"

RIGHTS: dict[str, list] = {
    # every hex/<r>/** sample and token; its commands reach the edge only to be refused there
    "observer": _SEE + _writer(COMMAND_KEYS),
    # the console, button, stop, tune: drive, switch mode, Stop, read and change the gains, pull the
    # robot's recordings (`hexwire record pull`)
    "operator": _SEE + _writer(COMMAND_KEYS + ("params/brain",)) + [
        ("ingress", ("query",), ("params/brain", RECORDINGS)),
        ("egress", ("declare_queryable", "reply"), ("params/brain", RECORDINGS)),
        ("ingress", ("liveliness_token",), ("alive/console/*", "alive/recorder/*", "alive/run/*")),
    ],
    # walk commands, the Stop, its own outputs and the gains' queryable
    "brain": _SEE + _writer(COMMAND_KEYS + ("brain/*",)) + [
        ("ingress", ("declare_queryable", "reply"), ("params/brain",)),
        ("egress", ("query", "put"), ("params/brain",)),
        ("ingress", ("liveliness_token",), ("alive/brain/*",)),
    ],
    # the simulator's true pose (a simulated robot with the secure config: tests, demos)
    "sim": _SEE + _writer(COMMAND_KEYS + ("sim/truth",)),
    # the recorder on the robot's Pi (deploy/hexwire-recorder.service): records everything, asks the
    # brain's gains for its metadata, serves its closed files to the operators; it moves nothing
    "recorder": _SEE + _writer(COMMAND_KEYS) + [
        ("ingress", ("query",), ("params/brain",)),
        ("egress", ("declare_queryable", "reply"), ("params/brain",)),
        ("ingress", ("liveliness_token",), ("alive/recorder/*",)),
        ("ingress", ("declare_queryable", "reply"), (RECORDINGS,)),
        ("egress", ("query",), (RECORDINGS,)),
    ],
}

# the `source` values each role's programs put in their commands
ROLE_SOURCES = {"operator": ("console", "button", "cli"), "brain": ("brain",)}
# who may put each of the edge's input keys under the secure config
PUTTERS = {"cmd_walk": ("operator", "brain"), "cmd_neutral": ("operator",), "cmd_servo_speed": ("operator", "brain"),
           "cmd_obstacle_gait": ("operator", "brain"), "mode_set": ("operator",), "cmd_stop": ("operator", "brain")}


def allowed_sources(name: str) -> frozenset[str]:
    """The sources a command on key-table name `name` may claim under the secure config: those of
    the roles allowed to put it. Anything else is a lie the edge refuses (reason source_role)."""
    return frozenset(s for role in PUTTERS.get(name, ()) for s in ROLE_SOURCES[role])


# the priority the edge's router gives each role's commands (hexwire's own publishers all use
# zenoh's default, "data", which no role has: a command still at "data" came from no role's id)
ROLE_PRIORITY = {"operator": "interactive_high", "brain": "interactive_low", "observer": "background",
                 "sim": "data_low", "recorder": "data_high"}
PRIORITY_ROLE = {p: r for r, p in ROLE_PRIORITY.items()}
# zenoh's priorities by number (int(zenoh.Priority.X), as a sample carries it)
PRIORITIES = {"real_time": 1, "interactive_high": 2, "interactive_low": 3, "data_high": 4, "data": 5, "data_low": 6,
              "background": 7}
_ROLE_BY_NUMBER = {PRIORITIES[p]: r for p, r in PRIORITY_ROLE.items()}


def role_of_priority(priority) -> str | None:
    """The role a command's priority (a zenoh.Priority or its number) marks, None for no role's."""
    return _ROLE_BY_NUMBER.get(int(priority))
# ids per certificate: the one in its config, and the next ZID_SLOTS - 1 for further processes
ZID_SLOTS = 16


def zid_slots(first: str) -> list[str]:
    """The ids of one certificate, from the first (lowercase hex, as zenoh writes ids)."""
    base = int(first, 16)
    return [f"{base + k:x}" for k in range(ZID_SLOTS)]


def refusal(name: str, role: str | None, source: str) -> str | None:
    """Why the edge refuses a command on key-table name `name` put by `role` (None: by no role's
    id) with `source`, under the secure config: "role" (the role may not put it), "source_role"
    (a source the role's programs do not send), or None."""
    if role not in PUTTERS.get(name, ()):
        return "role"
    if source not in ROLE_SOURCES[role]:
        return "source_role"
    return None
