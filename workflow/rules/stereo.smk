# stereo stage: rules land with their issue.
