"""`hexwire keys`: the certificates, keys and zenoh configs of a secure deployment."""
