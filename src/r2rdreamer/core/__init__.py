"""The data model every stage speaks: ``Episode`` and its streams, action layouts, lazy frame
sequences, disk-backed frame stores, the input error (exit code 2), and the one typed parser
(``mapping.from_mapping``) every config and metadata file goes through."""
