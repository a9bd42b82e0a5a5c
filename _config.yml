# Jupyter Book 1.x configuration of the acteach book.
# Build: jupyter-book build . -W --keep-going   (the book lives in book/, the notebooks in notebooks/)

title: "acteach: Advantage Actor-Critic, derived and reproduced"
author: The acteach authors
only_build_toc_files: true

exclude_patterns:
  - _build
  - .venv
  - README.md
  - tests
  - benchmarks
  - scripts
  - .github
  - "**.ipynb_checkpoints"
  - .pytest_cache
  - "*.egg-info"

# The book shows the notebooks' committed outputs: the test command re-executes every notebook under nbval and
# compares each output with them, so the pages render exactly what was verified (scripts/execute_notebooks.py
# writes them).
execute:
  execute_notebooks: "off"

parse:
  myst_enable_extensions:
    - amsmath
    - dollarmath
    - colon_fence
    - deflist
    - substitution
    - linkify

bibtex_bibfiles:
  - book/references.bib

launch_buttons:
  notebook_interface: jupyterlab
  binderhub_url: https://mybinder.org
  colab_url: https://colab.research.google.com

# The one place the repository's address is set (to publish your own copy, change url and branch): the launch,
# repository and issue buttons use it, and scripts/execute_notebooks.py stamps it into every notebook's install cell.
repository:
  url: https://github.com/acteach/acteach
  path_to_book: ""
  branch: main

html:
  favicon: book/_static/favicon.svg
  use_repository_button: true
  use_issues_button: true
  use_multitoc_numbering: true
  home_page_in_navbar: true

sphinx:
  extra_extensions:
    - sphinx_exercise
    # Ships MathJax 3.2.2 and copies it to _build/html/_static/mathjax: the book renders equations offline.
    - sphinx-mathjax-offline
  local_extensions:
    acteach_html: book/_ext
    acteach_glue: book/_ext  # {glue:figure} from another page (a notebook's figure in its chapter)
  # Merge the keys below into the configuration Jupyter Book derives from this file instead of replacing it
  # (html_theme_options also carries the repository and launch-button settings above).
  recursive_update: true
  config:
    nb_execution_raise_on_error: true
    nb_merge_streams: true
    bibtex_reference_style: author_year
    bibtex_default_style: acteach_author_year  # defined in book/_ext/acteach_html.py
    html_show_copyright: false
    mathjax_path: mathjax/tex-chtml.js
    # Without these two packages a TeX mistake is typeset as an error box (mjx-merror) instead of being shown as
    # source or as red text, so the browser test can find it.
    mathjax3_config:
      tex:
        packages:
          "[-]": [noerrors, noundefined]
    exercise_style: solution_follow_exercise
    numfig: true
    math_numfig: true
    math_eqref_format: "({number})"
    html_context:
      default_mode: auto  # light or dark, as the reader's system prefers
    html_theme_options:
      use_download_button: true
      use_fullscreen_button: true
