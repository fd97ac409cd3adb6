#!/bin/sh
# Regenerates the figures of docs/gallery: every style on a decorated sample vessel, and
# the composite style on other sample finds and on real scans from ../shared/data (when it is
# there). All at 1:2 and 150 dpi (2.95 px per mm), white background.
set -eu
cd "$(dirname "$0")/../.."
cargo build --release --quiet
sherd=target/release/sherd
out=docs/gallery
scale="--scale 1:2 --dpi 150"
for style in phong diffuse headlight cartoon exaggerated curvature composite occlusion \
    stipple hatch hatch_principal; do
    $sherd render sample-archive/source/KBS-G7-2.ply --units mm --style "$style" $scale \
        -o "$out/KBS-G7-2-$style.png"
done
$sherd render sample-archive/source/KBS-G5-1.ply --units mm $scale -o "$out/KBS-G5-1-composite.png"
$sherd render sample-archive/source/KBS-G16-3.ply --units mm $scale -o "$out/KBS-G16-3-composite.png"
$sherd render sample-archive/source/KBS-G16-3.ply --units mm --view top $scale \
    -o "$out/KBS-G16-3-composite-top.png"
# plates at 4 px per paper mm (a screen's resolution; the default 12 px/mm is for print)
plate="--px-per-mm 4"
$sherd plate sample-archive/source/KBS-G7-2.ply --units mm $plate -o "$out/plate-KBS-G7-2.png"
$sherd plate sample-archive/source/KBS-G16-3.ply --units mm --reconstruct $plate \
    -o "$out/plate-KBS-G16-3-reconstructed.png"
$sherd plate sample-archive/source/KBS-G18-4.ply --units mm $plate -o "$out/plate-KBS-G18-4.png"
$sherd unroll sample-archive/source/KBS-G7-2.ply --units mm --kind cone --band 40:75 \
    --scale 1:2 --dpi 150 -o "$out/unroll-KBS-G7-2.png"
data=../shared/data
if [ -d "$data" ]; then
    $sherd plate "$data/vessels_gso/red_bowl.obj" --units m $plate -o "$out/plate-red_bowl.png"
    $sherd render "$data/vessels_gso/red_bowl.obj" --units m $scale -o "$out/red_bowl-composite.png"
    for style in composite curvature; do
        $sherd render "$data/artefacts/odedstein/nefertiti-lowres.obj" --units mm --style "$style" \
            $scale -o "$out/nefertiti-$style.png"
    done
fi
