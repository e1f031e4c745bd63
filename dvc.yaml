# The pipeline's stages are added as they are built (see README).
stages: {}
