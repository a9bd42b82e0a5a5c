# Test everything, publish the book that was tested, check the run hashes on other runners' CPUs, and once a week
# regenerate everything from scratch.
#
# test:       the README's test command (notebooks under nbval replaying the stored results, a sample of those
#             results retrained bit for bit, unit tests, the Colab-like fresh runtime, the book build and the
#             browser check); the HTML it built and checked becomes the Pages artifact.
# deploy:     (pushes to main) publishes that artifact as it is: the published book is the tested book, once the
#             test job has checked that the notebooks' install cells install from this repository.
# hashes:     on two runner images, whatever CPU each gets (Intel or AMD): trains a cheap subset of runs and writes
#             the CPU, the math path its libraries report and the verdict into the job summary
#             (scripts/check_hashes.py). A runner whose bits differ is reported there and as a warning; it does
#             not fail the push.
# reproduce:  (weekly, or by hand) the README's main job: every run retrained and compared with the stored one.
name: book

on:
  push:
    branches: [main]
  pull_request:
  workflow_dispatch:
  schedule:
    - cron: "17 3 * * 1"  # Mondays, 03:17 UTC

permissions:
  contents: read

defaults:
  run:
    shell: bash  # with -o pipefail

concurrency:
  group: book-${{ github.ref }}
  cancel-in-progress: ${{ github.event_name == 'pull_request' }}

jobs:
  test:
    if: github.event_name != 'schedule'
    runs-on: ubuntu-24.04
    timeout-minutes: 90
    steps:
      - uses: actions/checkout@v7
      - uses: actions/setup-python@v7
        with:
          # 3.13 for the fresh-runtime test (tests/test_fresh_runtime.py); 3.11, listed last, is the default.
          python-version: |
            3.13
            3.11
          cache: pip
          cache-dependency-path: |
            pyproject.toml
            constraints.txt
      # The runner image ships Chromium and Google Chrome on PATH; the browser test takes the first it finds.
      - name: Test the package, the notebooks and the book
        run: bash scripts/test.sh
      - name: Upload the book's build log and screenshots
        if: failure()
        uses: actions/upload-artifact@v7
        with:
          name: book-build-log-and-screenshots
          path: |
            _build/book-build.log
            _build/screenshots
          if-no-files-found: ignore
          retention-days: 14
      # The notebooks' install cells install repository.url at repository.branch (_config.yml): a deploy whose
      # cells would install another repository, or a branch that does not exist, fails here.
      - name: The install cells install from this repository, at a branch it has
        if: github.event_name == 'push' && github.ref == 'refs/heads/main'
        run: .venv/bin/python scripts/execute_notebooks.py --check-source "$GITHUB_REPOSITORY"
      - name: Hand the tested book to the deploy job
        if: github.event_name == 'push' && github.ref == 'refs/heads/main'
        uses: actions/upload-pages-artifact@v5
        with:
          path: _build/html

  deploy:
    needs: test
    if: github.event_name == 'push' && github.ref == 'refs/heads/main'
    runs-on: ubuntu-24.04
    timeout-minutes: 30
    permissions:
      pages: write
      id-token: write
      contents: read
    concurrency:
      group: pages
      cancel-in-progress: false
    environment:
      name: github-pages
      url: ${{ steps.deployment.outputs.page_url }}
    steps:
      - id: deployment
        uses: actions/deploy-pages@v5

  hashes:
    name: run hashes on ${{ matrix.image }}
    strategy:
      fail-fast: false
      matrix:
        image: [ubuntu-24.04, ubuntu-22.04]
    runs-on: ${{ matrix.image }}
    timeout-minutes: 30
    steps:
      - uses: actions/checkout@v7
      - uses: actions/setup-python@v7
        with:
          python-version: "3.11"
          cache: pip
          cache-dependency-path: |
            pyproject.toml
            constraints.txt
      - name: The CPU of this runner
        run: lscpu
      - name: Install the pinned package (no book tools)
        run: bash scripts/setup.sh ""
      - name: Train the check set and compare its hashes with the book's
        run: |
          if ! .venv/bin/python scripts/check_hashes.py --summary "$GITHUB_STEP_SUMMARY"; then
            echo "::warning::this runner's CPU does not give the book's bits: see the job summary"
          fi

  reproduce:
    if: github.event_name == 'schedule' || github.event_name == 'workflow_dispatch'
    runs-on: ubuntu-24.04
    timeout-minutes: 360
    steps:
      - uses: actions/checkout@v7
      - uses: actions/setup-python@v7
        with:
          python-version: "3.11"
          cache: pip
          cache-dependency-path: |
            pyproject.toml
            constraints.txt
      - name: The CPU of this runner
        run: lscpu
      - name: Retrain every run the book shows and compare it with the stored one
        run: bash scripts/reproduce.sh
