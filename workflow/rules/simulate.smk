# simulate stage: rules land with their issue.
