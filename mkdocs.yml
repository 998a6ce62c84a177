site_name: symse3
site_description: Geometric motion control on SE(3) with CasADi — a reproduction of Altafini (2003)
docs_dir: docs
strict: true
# Every page must be in the nav, and every link and anchor must resolve: with strict: true these
# warnings fail the build (`mkdocs build --strict`, run by .ci/run).
validation:
  omitted_files: warn
  absolute_links: warn
  unrecognized_links: warn
  anchors: warn
exclude_docs: |
  _griffe/
  _hooks/
hooks:
  - docs/_hooks/site.py
  - docs/_hooks/numbers.py
theme:
  name: material
  font: false  # the system fonts: no request to a font service
  features:
    - navigation.sections
    - navigation.top
    - content.code.copy
markdown_extensions:
  - admonition
  - tables
  - attr_list
  - toc:
      permalink: true
  - pymdownx.arithmatex:
      generic: true
  - pymdownx.highlight
  - pymdownx.superfences
# MathJax is served with the site (copied from the mathjax package by docs/_hooks/site.py): the
# site renders its formulas offline and loads nothing from the network.
extra_javascript:
  - javascripts/mathjax.js
  - javascripts/mathjax/tex-chtml.js
extra_css:
  - stylesheets/extra.css
plugins:
  - search
  - mkdocstrings:
      handlers:
        python:
          paths: [.]
          options:
            docstring_style: numpy
            extensions:
              - docs/_griffe/doctest_fences.py:DoctestFences
            show_source: false
            show_root_heading: true
            show_root_full_path: true
            show_symbol_type_heading: true
            members_order: source
            merge_init_into_class: true
            show_signature_annotations: true
            filters: ["!^_"]
            heading_level: 2
nav:
  - Home: index.md
  - Getting started: getting-started.md
  - Conventions: conventions.md
  - Theory to code: theory-to-code.md
  - The paper's slips: paper-slips.md
  - Tutorials:
      - A De Casteljau curve in five lines: tutorials/casteljau.md
      - Solving and comparing the OCP: tutorials/ocp.md
      - Your own URDF, its controller in C: tutorials/urdf-codegen.md
      - Calling the generated C from your loop: tutorials/c-loop.md
      - Your robot on a mobile base: tutorials/mobile-base.md
      - A MuJoCo Menagerie arm: tutorials/mjcf.md
  - Topics:
      - Metric geometry (Section 2): metric.md
      - De Casteljau splines (Section 3.2): casteljau.md
      - The acceleration-cost OCP (Section 3.1): ocp.md
      - The robot (Sections 5, 6.1): robot.md
      - Differential IK (Section 6.2.3): ik.md
      - Workspace control (Section 4): control.md
      - Closed-loop simulator (Section 6.3): simulator.md
      - Workspace vs joint control (Figures 9–10, study): study-control.md
      - Concurrency and caching: concurrency.md
  - Benchmarks: benchmarks.md
  - Architecture: architecture.md
  - API reference:
      - Lie groups:
          - symse3.so3: api/so3.md
          - symse3.se3: api/se3.md
      - Metric and curves:
          - symse3.metric: api/metric.md
          - symse3.casteljau: api/casteljau.md
      - Robot and control:
          - symse3.robot: api/robot.md
          - symse3.redundancy: api/redundancy.md
          - symse3.limits: api/limits.md
          - symse3.control: api/control.md
      - IK and optimal control:
          - symse3.ik: api/ik.md
          - symse3.ocp: api/ocp.md
      - Simulator:
          - symse3.sim: api/sim.md
          - symse3.sim.step: api/sim.step.md
          - symse3.sim.run: api/sim.run.md
          - symse3.sim.mujoco_plant: api/sim.mujoco_plant.md
      - Code generation:
          - symse3.codegen: api/codegen.md
          - symse3.codegen.cfunction: api/codegen.cfunction.md
          - symse3.codegen.compiler: api/codegen.compiler.md
          - symse3.codegen_robot: api/codegen_robot.md
      - Figures, report, replay:
          - symse3.figures: api/figures.md
          - symse3.report: api/report.md
          - symse3.replay: api/replay.md
