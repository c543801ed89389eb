"""The file layer at the edge: schemas, loading and dumping every file kind (untrusted bytes: dexmanip.untrusted)."""
