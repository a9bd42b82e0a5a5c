# Table of contents of the acteach book (Jupyter Book 1.x).
# The companion notebooks go under chapters 3 to 8 as `sections:`.
format: jb-book
root: book/intro
chapters:
  - file: book/notation
  - file: book/advantage
  - file: book/critic
  - file: book/batch_online
  - file: book/networks
  - file: book/data_handling
  - file: book/reproduction
