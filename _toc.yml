# Table of contents (Jupyter Book 1.x, sphinx-external-toc). Paths are relative to the repo root
# and have no extension; book/build.py stages the executed notebooks under the same paths. The
# video_* pages are runs of the template src/replicate/templates/behaviour_video.ipynb, one per synthetic video and
# one per real clip (a page saying the clip is missing stands in where ../shared is absent).
format: jb-book
root: book/intro
chapters:
  - file: book/method
  - file: book/synthetic_faces
  - file: book/appearance_model
  - file: book/table1
    sections:
      - file: book/video_no
      - file: book/video_expressions
      - file: book/video_dialog
      - file: book/video_stress
  - file: book/real_footage
    sections:
      - file: book/video_cap12_edit
      - file: book/video_cap13_edit2
  - file: book/interpretations
    sections:
      - file: book/sweep
  - file: book/baselines
