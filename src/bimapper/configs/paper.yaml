# The paper / nuScenes configuration: the schema's defaults (SPEC sections 4, 5, 7), named.
name: paper
