# The documentation site: `mkdocs serve` to read it, `mkdocs build --strict` (make lint) to check it:
# a broken link or anchor, or a page of docs/ missing from the nav, fails the build.
site_name: cartpendulum-cosim
site_description: Prove a controller on a plant FMU before it meets the hardware.
docs_dir: docs
site_dir: site
strict: true

theme:
  name: material
  font: false  # no web fonts fetched: the site reads offline
  features:
    - navigation.sections
    - content.code.copy

markdown_extensions:
  - admonition
  - attr_list
  - tables
  - toc:
      permalink: true

validation:
  omitted_files: warn
  absolute_links: warn
  unrecognized_links: warn
  anchors: warn

not_in_nav: |
  /README.md

nav:
  - Home: index.md
  - Install: install.md
  - Using it:
      - Running scenarios: running.md
      - Scenario reference: scenario-reference.md
      - Looking at results: results.md
      - Figures and pages: figures-and-pages.md
      - Open-loop input and step response: open-loop.md
      - The command line: command-line.md
      - The Python API: python-api.md
      - Output: output.md
      - Fault cases: fault-cases.md
      - Physical limits: physical-limit.md
  - Your own plant:
      - Vendor FMUs: vendor-fmus.md
  - Campaigns:
      - cosim sweep: campaigns.md
      - The sweep folder: sweep-folder.md
      - Falsification: falsification.md
      - Requirements: requirements.md
  - Handing over:
      - The C controller FMU: handoff.md
      - SSP and real time: ssp-and-realtime.md
  - The control problem:
      - The paper and how it is read: paper.md
      - The estimator: estimator.md
      - Metrics: metrics.md
      - Comparison of the methods: comparison.md
  - Inside:
      - Speed: speed.md
      - The compiled loop: compiled-loop.md
      - Layout of the code: layout.md
      - House rules: house-rules.md
      - Mutation testing: mutation.md
