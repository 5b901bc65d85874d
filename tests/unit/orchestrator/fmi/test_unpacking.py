"""An instance unpacks what it can use of its FMU: modelDescription.xml, resources/ and this
platform's binaries; not sources/, documentation/ or other platforms' binaries."""

import fmpy

from orchestrator.fmi.instance import needed_member


def test_an_instance_unpacks_the_description_resources_and_this_platforms_binaries_only():
    kept = ["modelDescription.xml", "resources/table.csv", "resources/", f"binaries/{fmpy.platform}/m.so",
            f"binaries/{fmpy.platform}/libdep.so", "model.png"]
    left = ["sources/model.c", "sources/", "documentation/index.html", "binaries/win64/m.dll",
            "binaries/darwin64/m.dylib", "binaries/"]
    assert [name for name in kept + left if needed_member(name)] == kept
