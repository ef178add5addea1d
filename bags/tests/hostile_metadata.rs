//! A `metadata.yaml` may only list files inside its bag: opening a bag never reads elsewhere.

use socialdrive_bags::BagReader;
use std::path::Path;

fn golden() -> &'static Path {
    Path::new(concat!(env!("CARGO_MANIFEST_DIR"), "/golden/seed0"))
}

#[test]
fn listed_files_outside_the_bag_are_refused_by_name() {
    let dir = tempfile::tempdir().unwrap();
    // A valid bag file beside the bag folder, which a climbing path would reach.
    std::fs::copy(golden().join("seed0_0.mcap"), dir.path().join("outside.mcap")).unwrap();
    let outside = dir.path().join("outside.mcap").display().to_string();
    let meta = std::fs::read_to_string(golden().join("metadata.yaml")).unwrap();
    for listed in ["../outside.mcap", outside.as_str(), "sub/../../outside.mcap"] {
        let bag = dir.path().join("bag");
        let _ = std::fs::remove_dir_all(&bag);
        std::fs::create_dir(&bag).unwrap();
        std::fs::copy(golden().join("seed0_0.mcap"), bag.join("seed0_0.mcap")).unwrap();
        std::fs::write(bag.join("metadata.yaml"), meta.replace("  - seed0_0.mcap", &format!("  - {listed}"))).unwrap();
        let e = BagReader::open(&bag).err().unwrap_or_else(|| panic!("`{listed}` was read")).to_string();
        assert!(e.contains(&format!("listed file `{listed}` is not a path inside the bag directory")), "{e}");
    }
    // Inside the folder, `./` included, is fine.
    let bag = dir.path().join("bag");
    std::fs::write(bag.join("metadata.yaml"), meta.replace("  - seed0_0.mcap", "  - ./seed0_0.mcap")).unwrap();
    let n = BagReader::open(&bag).unwrap().info().message_count;
    assert_eq!(n, BagReader::open(golden()).unwrap().info().message_count);
}
