# products stage: rules land with their issue.
