"""`hexwire keys init|issue|revoke|list`: what a secure deployment needs (keys/README.md)."""

from __future__ import annotations

import argparse
import json

from hexwire.roles import ROLES
from hexwire.usage import fail

from .store import DEFAULT_LISTEN, Deployment, KeysError


def register(sub) -> None:
    k = sub.add_parser("keys", help="certificates, keys and zenoh configs of a secure deployment (TLS + access control)",
                       description="Makes a certificate authority for one robot, the robot's certificate and the edge's "
                       "zenoh config (DIR/robot.json5), and a certificate and zenoh config per laptop or process. "
                       "Key files are written 0600 and never printed.")
    ks = k.add_subparsers(dest="keys_command", required=True, metavar="ACTION")
    i = ks.add_parser("init", help="a CA, the robot's certificate and DIR/robot.json5",
                      description="Creates a certificate authority for the robot, the robot's certificate and key, "
                      "DIR/keys.json and DIR/robot.json5, the edge's zenoh config: a router on TLS with client "
                      "certificates required and access control on, deny by default.")
    i.add_argument("dir", metavar="DIR", help="the deployment folder (made 0700 if new; must not hold a deployment already)")
    i.add_argument("--robot", metavar="R", required=True, help="the robot id (the certificate's common name)")
    i.add_argument("--listen", metavar="ENDPOINT", default=DEFAULT_LISTEN, help=f"where the edge listens (default {DEFAULT_LISTEN})")
    i.add_argument("--host", metavar="NAME_OR_IP", action="append", help="a name or address the laptops reach the "
                   "robot by, in its certificate (repeat; default: the listen address unless 0.0.0.0, localhost, "
                   "127.0.0.1, R and R.local)")
    i.set_defaults(run=_run(_init))
    s = ks.add_parser("issue", help="a certificate and DIR/NAME.json5 for one laptop or process",
                      description="Creates a certificate (common name NAME) for one laptop or process in a role, and "
                      "DIR/NAME.json5, the zenoh config it passes with --zenoh-config; adds NAME to the role's subject "
                      "in DIR/robot.json5 (restart the edge with it).")
    s.add_argument("dir", metavar="DIR")
    s.add_argument("name", metavar="NAME", help="its common name: lowercase letters, digits, '-'; unique in DIR")
    s.add_argument("--role", choices=ROLES, required=True, help="observer: sees hex/<r>/**; operator: also drives, "
                   "switches mode, obstacle gait, Stop, gains, pulls recordings; brain: walk and obstacle gait "
                   "commands and its own outputs; sim: the simulator's "
                   "truth; recorder: the robot's own recorder, sees hex/<r>/** and serves its files (hexwire record --serve)")
    s.add_argument("--connect", metavar="ENDPOINT", help="the edge's endpoint (default: the robot's first host at "
                   "the listen port)")
    s.set_defaults(run=_run(_issue))
    r = ks.add_parser("revoke", help="take NAME out of DIR/robot.json5's access control (restart the edge after)",
                      description="Marks NAME's certificate revoked in DIR/keys.json and takes its common name out of "
                      "DIR/robot.json5's access control; the edge, restarted with it, gives that certificate nothing "
                      "(zenoh has no revocation list to rely on).")
    r.add_argument("dir", metavar="DIR")
    r.add_argument("name", metavar="NAME")
    r.set_defaults(run=_run(_revoke))
    ls = ks.add_parser("list", help="every certificate: name, role, common name, serial, zenoh id, not-after, revoked",
                       description="Prints every certificate of DIR: name, role, common name, serial, first zenoh id, "
                       "not-after, revoked; no key is ever printed.")
    ls.add_argument("dir", metavar="DIR")
    ls.add_argument("--json", action="store_true", help="one JSON document on stdout")
    ls.set_defaults(run=_run(_list))


def _run(action):
    def run(args: argparse.Namespace) -> int:
        try:
            return action(args)
        except KeysError as exc:
            return fail(f"keys {args.keys_command}", str(exc))
    return run


def _written(paths) -> None:
    for p in paths:
        print(f"wrote {p}")


def _init(args) -> int:
    d = Deployment(args.dir)
    _written(d.init(args.robot, args.listen, args.host))
    connect = d.load()["connect"]
    print(f"the robot's certificate names {', '.join(d.load()['hosts'])}; issued configs connect to {connect}"
          + ("" if args.host else " (give the robot's address with --host, or --connect to issue)"))
    print(f"next: hexwire keys issue {args.dir} NAME --role operator; the edge: hexwire edge --zenoh-config "
          f"{d.dir / 'robot.json5'}")
    return 0


def _issue(args) -> int:
    d = Deployment(args.dir)
    _written(d.issue(args.name, args.role, args.connect))
    print(f"updated {d.dir / 'robot.json5'}: restart the edge with it")
    return 0


def _revoke(args) -> int:
    d = Deployment(args.dir)
    c = d.revoke(args.name)
    print(f"revoked {c['name']} ({c['role']}, serial {int(c['serial']):x}); updated {d.dir / 'robot.json5'}: "
          "restart the edge with it (systemctl restart hexwire-edge)")
    return 0


def _list(args) -> int:
    certs = Deployment(args.dir).certificates()
    if args.json:
        print(json.dumps({"certificates": certs}))
        return 0
    rows = [(c["name"], c["role"], c["cn"], f"{int(c['serial']):x}", c.get("zid", ""),
             c["not_after"], "yes" if c["revoked"] else "no") for c in certs]
    head = ("name", "role", "common name", "serial", "zenoh id", "not after", "revoked")
    widths = [max(len(r[k]) for r in rows + [head]) for k in range(len(head))]
    for r in [head] + rows:
        print("  ".join(v.ljust(w) for v, w in zip(r, widths)).rstrip())
    return 0
