# Table of contents (Jupyter Book 1.x, sphinx-external-toc). Paths are relative to the repo root
# and have no extension; book/build.py stages the executed notebooks under the same paths.
format: jb-book
root: book/intro
chapters:
  - file: book/synthetic_faces
  - file: book/appearance_model
