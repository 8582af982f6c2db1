# The documentation site: `pip install -e ".[docs]"`, then `mkdocs serve` (or `mkdocs build
# --strict`, as CI runs it: a broken link, a page missing from the navigation or a docstring
# the reference cannot read fails the build).
site_name: cvpst
site_description: Optimal-control studies of power-split continuously variable transmissions
docs_dir: docs
strict: true
theme:
  name: material
  features: [navigation.sections, content.code.copy]
markdown_extensions:
  - tables
  - admonition
  - toc:
      permalink: true
  - pymdownx.superfences
  - pymdownx.snippets:
      base_path: ["."]
      check_paths: true
plugins:
  - search
  - mkdocstrings:
      handlers:
        python:
          paths: ["."]
          options:
            docstring_style: null
            show_source: false
            show_root_heading: true
            members_order: source
            filters: ["!^_"]
validation:
  nav:
    omitted_files: warn
    not_found: warn
  links:
    not_found: warn
    anchors: warn
nav:
  - Home: index.md
  - Commands: commands.md
  - Results: results.md
  - Real cars: validation.md
  - Architecture: architecture.md
  - The model:
      - The chain of one interval: powertrain.md
      - Engine: engine.md
      - Vehicles: vehicles.md
      - Drive cycles and logs: cycles.md
      - Where it departs from the thesis: thesis-departures.md
  - The optimisation:
      - The optimal-control problem: ocp-design.md
      - Comparing layouts: compare.md
      - Schedule maps: schedule-map.md
      - Design sweeps: sweep.md
      - Sensitivities: sensitivity.md
      - Performance: performance.md
  - Extending: extending.md
  - Conventions: CONVENTIONS.md
  - API reference:
      - models: reference/models.md
      - drive_cycles: reference/drive_cycles.md
      - ocp: reference/ocp.md
      - cvpst: reference/cvpst.md
  - Changelog: changelog.md
