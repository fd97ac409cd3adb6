use sherd::mesh::io::{load, LoadOptions};
use sherd::mesh::stats::MeshStats;
#[test]
fn explore() {
    for f in ["vessels_gso/red_bowl.obj","vessels_gso/plate.obj","vessels_gso/glazed_rim_porcelain_ramekin.obj","artefacts/odedstein/demosthenes-low-res.obj","artefacts/odedstein/nefertiti-lowres.obj","artefacts/odedstein/skull_low_resolution.obj","sherds_pointclouds_aafr/Pot_obj1.ply","sherds_pointclouds_aafr/Pot_obj2.ply", "artefacts/smithsonian_USNM1145291/", "profiles_2d_terra_sigillata_smoggii/Drag.33.svg", "tables_archdata/BACups.rda"] {
        let p = std::path::Path::new("../shared/data").join(f);
        let t = std::time::Instant::now();
        match load(&p, &LoadOptions::default()) {
            Ok(s) => { let st = MeshStats::compute(&s.mesh); println!("{f}: {:?} v={} t={} n={:?} uv={:?} c={:?} units={} {} warn={:?}\n   {:?} {:?}", s.format, s.mesh.positions.len(), s.mesh.triangles.len(), s.mesh.normals.as_ref().map(|v|v.len()), s.mesh.uvs.as_ref().map(|v|v.len()), s.mesh.colors.as_ref().map(|v|v.len()), s.units, s.units_guessed, s.warnings, st, t.elapsed()); }
            Err(e) => println!("{f}: ERR {e}"),
        }
    }
    for d in ["artefacts/smithsonian_USNM1145291", "artefacts/mask_bali_glTF"] { for e in std::fs::read_dir(std::path::Path::new("../shared/data").join(d)).unwrap() { let p = e.unwrap().path(); match load(&p, &LoadOptions::default()) { Ok(_) => println!("{p:?} ok"), Err(e) => println!("ERR {e}") } } }
}
