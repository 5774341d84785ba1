# The documentation site: `make docs` builds it into site/ (`mkdocs build --strict`: a warning,
# a broken link or anchor fails the build; the suite runs the same build).
site_name: skillprior
site_description: Learning relevant features for manipulation skills with meta-level priors
repo_name: skillprior
docs_dir: docs
site_dir: site
strict: true
# committed run artefacts (the main job's table and charts), shown by the pages, not pages
not_in_nav: |
  /runs/
theme:
  name: material
  features: [navigation.sections, content.code.copy]
validation:
  omitted_files: warn
  absolute_links: warn
  unrecognized_links: warn
  anchors: warn
markdown_extensions:
  - admonition
  - tables
  - toc: {permalink: true}
  - pymdownx.superfences
  - pymdownx.highlight
plugins:
  - search
  - mkdocstrings:
      handlers:
        python:
          paths: [.]
          options:
            docstring_style: google
            # the types are the signatures'; a docstring states shapes and units instead
            docstring_options: {warn_missing_types: false}
            show_source: false
            show_root_heading: false
            members_order: source
            filters: ["!^_"]
            show_if_no_docstring: false
nav:
  - Home: index.md
  - Installing and testing: install.md
  - The learning core in Python: learning_core.md
  - Your own task: tasks.md
  - Your own demonstrations: demonstrations.md
  - Formats of the field: formats.md
  - Sweeps on SLURM and on one machine: cluster.md
  - The method: concepts.md
  - Layout and data flow: layout.md
  - Decisions the paper leaves open: decisions.md
  - The simulated world and perception: world.md
  - Perception without simulator truth: truth_free_perception.md
  - The experiments: experiments.md
  - Performance: performance.md
  - Known limitations: limitations.md
  - API reference:
      - api/data.md
      - api/dmp.md
      - api/prior.md
      - api/ssvs.md
      - api/features.md
      - api/skill.md
      - api/perception.md
      - api/learn.md
