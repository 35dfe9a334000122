# The documentation site: the pages of docs/ and the API reference rendered from the
# docstrings (mkdocstrings). Offline: no remote inventories, nothing fetched at build time.
#   pip install -e ".[docs]" && mkdocs build --strict     # writes site/
site_name: pinfollow
site_description: Intent-aware leader-follower control of kinematically redundant chains (ICRA 2021) on Pinocchio
docs_dir: docs
site_dir: site
strict: true
theme:
  name: mkdocs
  highlightjs: false
  locale: en
nav:
  - Home: index.md
  - The method: method.md
  - Metrics: metrics.md
  - Configs: config.md
  - Models: models.md
  - Agents (followers, leaders): agents.md
  - Device bridge: bridge.md
  - Motion capture: mocap.md
  - The study with a person: study.md
  - Personalisation: personalisation.md
  - Clusters: cluster.md
  - Outputs: outputs.md
  - Safety: safety.md
  - Viewer: viewer.md
  - Reproduction of the paper: reproduction.md
  - Performance: performance.md
  - API reference: api.md
hooks:
  - scripts/docs_hooks.py  # the agent tables of config.md, from the declarations
markdown_extensions:
  - toc:
      permalink: true
  - tables
  - fenced_code
plugins:
  - search
  - mkdocstrings:
      default_handler: python
      handlers:
        python:
          paths: [.]
          options:
            docstring_style: google
            show_source: false
            show_root_heading: true
            show_root_full_path: true
            members_order: source
            heading_level: 2
            filters: ["!^_"]
            merge_init_into_class: true
validation:
  omitted_files: warn
  absolute_links: warn
  unrecognized_links: warn
  anchors: warn
