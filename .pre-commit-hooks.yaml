- id: pbrtool-lint
  name: pbrtool lint
  description: Check Filament material files for physically plausible values.
  entry: pbrtool lint
  language: python
  files: \.json$
  types: [json]
