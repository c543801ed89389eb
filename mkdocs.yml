site_name: dexmanip
site_description: Task-oriented grasp analysis of multi-fingered hands (directional manipulability on Pinocchio)
docs_dir: docs
strict: true
nav:
  - Home: index.md
  - API reference:
      - Top level: api/dexmanip.md
      - Vocabulary: api/vocabulary.md
      - Hands: api/hand.md
      - Grasps: api/grasp.md
      - Manipulability: api/manipulability.md
      - Analysis and quality: api/analysis.md
      - Studies: api/studies.md
      - Files: api/io.md
plugins:
  - search
  - mkdocstrings:
      handlers:
        python:
          paths: [src]
          options:
            docstring_style: numpy
            show_source: false
            show_root_heading: true
            members_order: source
            filters: ["!^_"]
