"""Floor 2, the description: what the user wrote, read and checked before any FMU is touched.

  config       the JSON system description (schema/system.schema.json, or one that extends another)
  valid_cache  data found valid against a schema, remembered between runs (no jsonschema import next time)
  merge        how an extending description and a variant merge over their base (one rule)
  jsonfile     reading JSON files safely (size, depth, duplicate keys, NaN)
  bounded      reading untrusted files within bounds (regular files, size before reading, XML without DTD)
  checks       limits of a run (steps, rows) checked at load time
  table        input tables: a CSV file of signals read and checked (line and column of a bad cell)
  ssp_import   an SSP 1.0 system (a .ssp or a folder) read as a system description
  ssp_paths    an SSP's connections joined end to end through system connectors, in linear time
  ssp_export   one variant exported as an SSP 1.0 archive (python -m cosim.description.ssp_export)
  single_fmu   one FMU run on its own: a description built in memory from the FMU and the command line
  schema/      the JSON Schemas: system, extension, sweep
"""
