# The documentation site: `pip install -e ".[docs]" && mkdocs build --strict`
# (or `mkdocs serve` to browse it). The build needs no network, and neither do the pages:
# formulas become MathML at build time (docs/hooks/mathml.py), fonts are the browser's.
site_name: refcla
site_description: >-
  Reference implementation of prioritized experience replay with the
  classification-and-swap memory reduction scheme (Shen & Tsai, IEEE SiPS 2019) in DDPG.
docs_dir: docs
site_dir: site
strict: true

theme:
  name: material
  font: false
  features:
    - navigation.sections
    - navigation.top
    - toc.follow
    - content.code.copy

nav:
  - Home: index.md
  - Specification: spec.md
  - Decisions: decisions.md
  - Architecture: architecture.md
  - Environments: environments.md
  - Golden format: golden-format.md
  - Cross-check: cross-check.md
  - Peer libraries: peers.md
  - Validation: validation.md
  - Performance: performance.md

# Files starting with an underscore are drafts, not pages;
# the hook is build code, not a page.
exclude_docs: |
  _*.md
  hooks/

hooks:
  - docs/hooks/mathml.py

extra_css:
  - stylesheets/extra.css

markdown_extensions:
  - tables
  - toc:
      permalink: true
  - attr_list
  - md_in_html
  - pymdownx.arithmatex:
      generic: true
  - pymdownx.superfences
  - pymdownx.highlight:
      use_pygments: true
  - pymdownx.betterem

validation:
  nav:
    omitted_files: warn
    not_found: warn
    absolute_links: warn
  links:
    not_found: warn
    anchors: warn
    absolute_links: warn
    unrecognized_links: warn
