"""The JSON files of schemas/ as package data: `hexwire.schema_files` is this folder in a checkout
and in an editable install, its copy in an installed wheel (the JSON tables and zenoh/; the test
vectors and gen_c.py's output stay in the repository). `hexwire.schemas` reads them."""
