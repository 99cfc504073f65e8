"""`hexwire console`: the web console (cli.py: the command; server.py: HTTP; hub.py: the event stream;
commands.py: page requests -> command messages; web/: the page)."""
