"""hexwire.ops: the laptop tools. Each is a sub-package above the parts it uses:
replay/ (recordings through the brain's core), tune/ (the corridor PID with python-control),
view/ (runs in rerun), console/ (the web console: server, event hub, commands, web page) and run/
(the supervisor behind `hexwire run`, at the top)."""
