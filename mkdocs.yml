# `make docs` builds this site into out/site/ with `mkdocs build --strict`: a broken link, a
# missing page or an API identifier that no longer resolves fails the build.
#
# Why mkdocs + mkdocstrings rather than Sphinx autodoc: the pages are plain Markdown that read
# the same on GitHub, and mkdocstrings' Python handler (griffe) reads the package statically.
# It documents the compiled extension `depthray._core` (Mesh, Camera, Scene) from the type stubs
# shipped with the package, `python/depthray/_core.pyi`, with their docstrings; autodoc would
# import the compiled module and see only its short runtime docstrings.
site_name: depthray
site_description: Depth images of triangle meshes
docs_dir: docs
site_dir: out/site
theme:
  name: readthedocs
  navigation_depth: 3
strict: true
validation:
  omitted_files: warn
  absolute_links: warn
  unrecognized_links: warn
  anchors: warn
exclude_docs: |
  *.py
nav:
  - Overview: index.md
  - Conventions: conventions.md
  - One mesh: one-mesh.md
  - Many views: many-views.md
  - Scenes of several meshes: scenes.md
  - A dataset: datasets.md
  - Shape retrieval: retrieval.md
  - The paper's tables: paper.md
  - Shape retrieval: retrieval.md
  - Benchmarks: BENCHMARKS.md
  - Extending: extending.md
  - API reference: reference.md
hooks:
  - docs/hooks.py
markdown_extensions:
  - toc:
      permalink: true
  - tables
  - fenced_code
  - admonition
plugins:
  - search
  - mkdocstrings:
      default_handler: python
      handlers:
        python:
          paths: [python]
          options:
            docstring_style: sphinx
            show_root_heading: true
            show_root_full_path: true
            show_source: false
            show_signature_annotations: true
            separate_signature: true
            members_order: source
            merge_init_into_class: true
            show_if_no_docstring: true
            allow_inspection: false
            filters: ["!^_"]
            extensions:
              - docs/griffe_rest.py
