"""`hexwire console`: the web console (server.py: HTTP and the event stream; web/: the page)."""
