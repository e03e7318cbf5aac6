site_name: vt-gym
site_description: >-
  Gymnasium tasks for a Franka Panda with two DIGIT vision-based tactile sensors in PyBullet:
  unplug, lift and detach rigid, soft and fragile objects.
docs_dir: docs
strict: true
theme:
  name: material
  features:
    - navigation.sections
    - navigation.top
    - content.code.copy
markdown_extensions:
  - tables
  - admonition
  - toc:
      permalink: true
  - pymdownx.superfences
# docs/baselines links to the committed results (figures); only the images are part of the site
exclude_docs: |
  baselines/**/*.md
  baselines/**/*.zip
  baselines/**/*.csv
  baselines/**/*.json
  baselines/**/*.toml
  baselines/**/*.yml
validation:
  omitted_files: warn
  absolute_links: warn
  unrecognized_links: warn
nav:
  - Home: index.md
  - Tasks and API: tasks.md
  - The simulated robot and physics: robot.md
  - The DIGIT sensor: digit.md
  - "One gel: the elastic-layer model": gel.md
  - Detection and the controller: controller.md
  - The grape bunch: bunch.md
  - Evaluation and training: evaluation.md
  - Results:
      - Table I in simulation: results/table1.md
      - Robustness: results/robustness.md
      - Detection report: results/detection.md
      - Learned policies: results/learned.md
      - Force and image (issue 25): results/contact.md
  - Performance: performance.md
  - Known limits: limits.md
  - Architecture: architecture.md
  - Notes:
      - The fruit model: notes/fruit-model.md
