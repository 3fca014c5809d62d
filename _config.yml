# Jupyter Book 1.x configuration (jupyter-book>=1,<2). This file is the source of truth:
# book/build.py copies it, with _toc.yml, into the staged source folder _build/src/.
title: "A model of facial behaviour — a replication"
author: "The replication authors"
copyright: "2025"
logo: ""
only_build_toc_files: true
exclude_patterns:
  - _build
  - .venv
  - .git
  - .ci
  - .pytest_cache
  - .hypothesis
  - "**.ipynb_checkpoints"
  - "**/__pycache__"
  - data
  - data_synth
  - src
  - tests
  - bench
  - "*.egg-info"
  - README.md
  - Thumbs.db
  - .DS_Store

# Notebooks are executed by papermill (book/build.py) before the HTML build; Sphinx never runs them.
# "off" must be quoted: a bare off is the YAML boolean false.
execute:
  execute_notebooks: "off"

parse:
  myst_enable_extensions:
    - colon_fence
    - dollarmath
    - amsmath
    - substitution
    - deflist


html:
  favicon: ""
  use_edit_page_button: false
  use_repository_button: false
  use_issues_button: false
  use_multitoc_numbering: true
  home_page_in_navbar: true
  baseurl: ""
  extra_footer: ""
  announcement: ""
  analytics:
    google_analytics_id: ""
    plausible_analytics_domain: ""
  comments:
    hypothesis: false
    utterances: false

# No Binder / JupyterHub / Colab / Thebe: the book is built and read offline.
launch_buttons:
  notebook_interface: classic
  binderhub_url: ""
  jupyterhub_url: ""
  colab_url: ""
  deepnote_url: ""
  thebe: false

repository:
  url: ""
  path_to_book: ""
  branch: main

latex:
  latex_documents:
    targetname: book.tex

sphinx:
  config:
    # Markdown printed by code cells (tables) is parsed as MyST.
    nb_render_markdown_format: myst
    html_show_copyright: false
    # Math renders offline: book/build.py copies MathJax (the django-static-mathjax package) into
    # _static/mathjax/; a relative mathjax_path is relative to _static.
    mathjax_path: mathjax/tex-chtml.js
# Videos: notebooks copy their MP4s into <book>/_static/videos/ (replicate.figures.publish_video).
# Jupyter Book adds a _static folder that exists at build time to html_static_path by itself, so
# they land in _build/html/_static/videos/ and the pages' relative <video src> URLs resolve.
