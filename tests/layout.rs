//! The live view's layout (`foxglove/supple.json`) against the settings its panels take in
//! Lichtblick v1.28.1 (commit 66adecb99, the build in `../shared/tools/lichtblick`): a key
//! the panel does not read at that place (the 3-D panel's label settings at its top level,
//! where `transforms` maps frame names to their settings) fails here, not in front of a
//! person at the arm.

use serde_json::Value;
use std::path::Path;

/// What a settings value must be.
enum Shape {
    /// An object with these keys, each of its shape (any may be left out).
    Object(&'static [(&'static str, Shape)]),
    /// An object from names the layout chooses (frames, topics, layers) to settings.
    Record(&'static Shape),
    /// A list of values of one shape.
    List(&'static Shape),
    Bool,
    Number,
    Text,
    /// A number or a text (Plot's `minYValue` takes either).
    NumberOrText,
    /// A few numbers (a vector, a quaternion).
    Numbers(usize),
    /// One of these texts.
    OneOf(&'static [&'static str]),
    /// Anything (a value the panel keeps whole, such as RawMessages' `expansion`).
    Any,
}

use Shape::*;

// packages/suite-base/src/panels/ThreeDeeRender/camera.ts, `CameraState`
const CAMERA: Shape = Object(&[
    ("distance", Number),
    ("perspective", Bool),
    ("phi", Number),
    ("target", Numbers(3)),
    ("targetOffset", Numbers(3)),
    ("targetOrientation", Numbers(4)),
    ("thetaOffset", Number),
    ("fovy", Number),
    ("near", Number),
    ("far", Number),
]);

// IRenderer.ts, `RendererConfig.scene.transforms`: the labels and axes of every frame
const SCENE_TRANSFORMS: Shape = Object(&[
    ("editable", Bool),
    ("showLabel", Bool),
    ("labelSize", Number),
    ("axisScale", Number),
    ("lineWidth", Number),
    ("lineColor", Text),
    ("enablePreloading", Bool),
    ("maxPreloadMessages", Number),
]);

// IRenderer.ts, `RendererConfig.scene`
const SCENE: Shape = Object(&[
    ("enableStats", Bool),
    ("backgroundColor", Text),
    ("labelScaleFactor", Number),
    ("ignoreColladaUpAxis", Bool),
    ("meshUpAxis", OneOf(&["y_up", "z_up"])),
    ("mainLightMode", OneOf(&["fixed", "headlight"])),
    ("directionalLightIntensity", Number),
    ("hemisphereLightIntensity", Number),
    ("transforms", SCENE_TRANSFORMS),
    ("syncCamera", Bool),
    ("topicsVisible", Bool),
]);

// renderables/FrameAxes.ts, `LayerSettingsTransform` (settings.ts `BaseSettings` and its own)
const FRAME: Shape = Object(&[("visible", Bool), ("frameLocked", Bool), ("xyzOffset", List(&Any)), ("rpyCoefficient", List(&Any))]);

// settings.ts, `LayerSettingsEntity`: a SceneUpdate topic's settings (BaseSettings and its own)
const TOPIC: Shape =
    Object(&[("visible", Bool), ("frameLocked", Bool), ("showOutlines", Bool), ("color", Text), ("selectedIdVariable", Text)]);

// renderables/Grids.ts, `LayerSettingsGrid` (settings.ts `CustomLayerSettings` and its own)
const LAYER: Shape = Object(&[
    ("visible", Bool),
    ("frameLocked", Bool),
    ("instanceId", Text),
    ("layerId", Text),
    ("label", Text),
    ("order", Number),
    ("frameId", Text),
    ("size", Number),
    ("divisions", Number),
    ("lineWidth", Number),
    ("color", Text),
    ("position", Numbers(3)),
    ("rotation", Numbers(3)),
]);

// IRenderer.ts, `ImageModeConfig`'s own keys (the layout sets none)
const IMAGE_MODE: Shape = Object(&[
    ("imageTopic", Text),
    ("calibrationTopic", Text),
    ("annotations", Record(&Any)),
    ("synchronize", Bool),
    ("rotation", Number),
    ("brightness", Number),
    ("contrast", Number),
    ("flipHorizontal", Bool),
    ("flipVertical", Bool),
    ("minValue", Number),
    ("maxValue", Number),
]);

// IRenderer.ts, `RendererConfig` (`publish` left out: the layout publishes nothing)
const THREE_D: Shape = Object(&[
    ("cameraState", CAMERA),
    ("followTf", Text),
    ("followMode", OneOf(&["follow-pose", "follow-position", "follow-none"])),
    ("scene", SCENE),
    ("transforms", Record(&FRAME)),
    ("topics", Record(&TOPIC)),
    ("layers", Record(&LAYER)),
    ("imageMode", IMAGE_MODE),
]);

// panels/Plot/utils/config.ts, `PlotPath`
const PLOT_PATH: Shape = Object(&[
    ("value", Text),
    ("enabled", Bool),
    ("color", Text),
    ("label", Text),
    ("timestampMethod", OneOf(&["receiveTime", "headerStamp"])),
    ("showLine", Bool),
    ("lineSize", Number),
]);

// panels/Plot/utils/config.ts, `PlotConfig`, with the panel's title: util/layout.ts's
// PANEL_TITLE_CONFIG_KEY, `lichtblickPanelTitle` since Lichtblick #518 (commit 0de84b5cf),
// `foxglovePanelTitle` in Foxglove Studio (#5225, commit ca573aa33); a `title` key shows in
// neither
const PLOT: Shape = Object(&[
    ("paths", List(&PLOT_PATH)),
    ("minXValue", Number),
    ("maxXValue", Number),
    ("minYValue", NumberOrText),
    ("maxYValue", NumberOrText),
    ("showLegend", Bool),
    ("legendDisplay", OneOf(&["floating", "top", "left", "none"])),
    ("showPlotValuesInLegend", Bool),
    ("showXAxisLabels", Bool),
    ("showYAxisLabels", Bool),
    ("isSynced", Bool),
    ("xAxisVal", OneOf(&["timestamp", "index", "custom", "currentCustom"])),
    ("xAxisLabel", Text),
    ("yAxisLabel", Text),
    ("followingViewWidth", Number),
    ("sidebarDimension", Number),
    ("lichtblickPanelTitle", Text),
    ("foxglovePanelTitle", Text),
]);

// panels/RawMessagesCommon/types.ts, `RawMessagesPanelConfig`
const RAW_MESSAGES: Shape = Object(&[
    ("diffEnabled", Bool),
    ("diffMethod", OneOf(&["custom", "previous message"])),
    ("diffTopicPath", Text),
    ("expansion", Any),
    ("showFullMessageForDiff", Bool),
    ("topicPath", Text),
    ("fontSize", Number),
]);

/// What is wrong with `v` against `shape`, each at its path in the layout.
fn check(v: &Value, shape: &Shape, at: &str, errs: &mut Vec<String>) {
    let wrong = |errs: &mut Vec<String>, what: &str| errs.push(format!("{at}: expected {what}, found {v}"));
    match shape {
        Object(keys) => {
            let Some(o) = v.as_object() else { return wrong(errs, "an object") };
            for (k, x) in o {
                match keys.iter().find(|(name, _)| name == k) {
                    Some((_, s)) => check(x, s, &format!("{at}.{k}"), errs),
                    None => errs.push(format!(
                        "{at}.{k}: not a key the panel reads here; expected one of {}",
                        keys.iter().map(|(n, _)| *n).collect::<Vec<_>>().join(", ")
                    )),
                }
            }
        }
        Record(s) => match v.as_object() {
            Some(o) => o.iter().for_each(|(k, x)| check(x, s, &format!("{at}[{k:?}]"), errs)),
            None => wrong(errs, "an object of named settings"),
        },
        List(s) => match v.as_array() {
            Some(a) => a.iter().enumerate().for_each(|(i, x)| check(x, s, &format!("{at}[{i}]"), errs)),
            None => wrong(errs, "a list"),
        },
        Bool if !v.is_boolean() => wrong(errs, "true or false"),
        Number if !v.is_number() => wrong(errs, "a number"),
        Text if !v.is_string() => wrong(errs, "a text"),
        NumberOrText if !(v.is_number() || v.is_string()) => wrong(errs, "a number or a text"),
        Numbers(n) if v.as_array().is_none_or(|a| a.len() != *n || !a.iter().all(Value::is_number)) => wrong(errs, &format!("{n} numbers")),
        OneOf(texts) if !v.as_str().is_some_and(|t| texts.contains(&t)) => wrong(errs, &format!("one of {}", texts.join(", "))),
        _ => {}
    }
}

/// The panel ids the layout tree places.
fn placed(v: &Value, out: &mut Vec<String>) {
    match v {
        Value::String(id) => out.push(id.clone()),
        Value::Object(o) => ["first", "second"].iter().filter_map(|k| o.get(*k)).for_each(|x| placed(x, out)),
        _ => {}
    }
}

fn errors_of(layout: &Value) -> Vec<String> {
    let mut errs = vec![];
    let Some(panels) = layout["configById"].as_object() else { return vec!["configById: expected an object".into()] };
    for (id, config) in panels {
        let kind = id.split('!').next().unwrap_or_default();
        let shape = match kind {
            "3D" => &THREE_D,
            "Plot" => &PLOT,
            "RawMessages" => &RAW_MESSAGES,
            _ => {
                errs.push(format!("{id}: a panel this test does not know; add its settings from Lichtblick's sources"));
                continue;
            }
        };
        check(config, shape, id, &mut errs);
    }
    let mut ids = vec![];
    placed(&layout["layout"], &mut ids);
    for id in &ids {
        if !panels.contains_key(id) {
            errs.push(format!("layout: places `{id}`, which configById does not hold"));
        }
    }
    for id in panels.keys().filter(|id| !ids.contains(id)) {
        errs.push(format!("configById: `{id}` is placed nowhere in the layout"));
    }
    errs
}

#[test]
fn the_layout_uses_only_the_settings_its_panels_read() {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("foxglove/supple.json");
    let layout: Value = serde_json::from_slice(&std::fs::read(&path).unwrap()).unwrap();
    let errs = errors_of(&layout);
    assert!(errs.is_empty(), "{}:\n{}", path.display(), errs.join("\n"));
    // the frames' labels are off (drawn over the arm, they hid it and nearly froze the page)
    assert_eq!(layout["configById"]["3D!supple-scene"]["scene"]["transforms"]["showLabel"], false);
}

#[test]
fn a_misplaced_setting_is_found() {
    // the layout as it was: the label settings at the 3-D panel's top level, where
    // `transforms` holds one entry per frame, so `showLabel` was read as a frame's name
    let bad = serde_json::json!({
        "configById": {
            "3D!s": { "transforms": { "showLabel": false, "axisScale": 0.5 }, "scene": { "enableStats": false } },
            "Plot!p": { "paths": [{ "value": "/a.b", "enabled": true, "timestampMethod": "headerStamp", "colour": "red" }] },
        },
        "layout": { "first": "3D!s", "second": "Plot!q" },
    });
    let errs = errors_of(&bad);
    for expect in [
        "3D!s.transforms[\"showLabel\"]: expected an object, found false",
        "3D!s.transforms[\"axisScale\"]: expected an object, found 0.5",
        "Plot!p.paths[0].colour: not a key the panel reads here",
        "layout: places `Plot!q`",
        "configById: `Plot!p` is placed nowhere",
    ] {
        assert!(errs.iter().any(|e| e.starts_with(expect)), "{expect}: {errs:#?}");
    }
    assert_eq!(errs.len(), 5, "{errs:#?}");
}
