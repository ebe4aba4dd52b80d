# preprocess stage: rules land with their issue.
