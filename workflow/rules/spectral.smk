# spectral stage: rules land with their issue.
