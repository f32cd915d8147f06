# The default profile is params.yaml itself; this overlay changes nothing.
{}
