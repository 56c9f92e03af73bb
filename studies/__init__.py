"""The published studies, one folder each, as plug-ins of the pipeline.

Each study registers itself (``pipeline.registry.STUDIES``) when the pipeline first looks a registry up:
its extra stages, its validation rules, its report sections and sweep tables, and the published figures
it is compared with. The core imports nothing from here.
"""
