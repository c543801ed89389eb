"""The file layer at the edge: reading untrusted bytes, schemas, loading and dumping every file kind."""
