"""The Python API's public names are the ones it documents."""

from pbrtool import api


def test_the_public_names_are_the_documented_ones():
    public = {name for name in dir(api) if not name.startswith("_")}
    assert public == set(api.__all__) | {"PreviewOptions"}  # (the older name of PreviewSettings, kept for a release)
    assert api.PreviewSettings is api.PreviewOptions
    assert all(name.endswith(("Settings", "Result", "Error", "Errors", "Scene", "Environment", "Material"))
               for name in api.__all__ if name[0].isupper())
