//! `dvgc firmware`: the deployable firmware for a blob. Builds the QEMU
//! image and the Crazyflie app's staticlib with the blob embedded, ships
//! the app folder (the same Makefile, Kbuild, config and glue as
//! `firmware/crazyflie-app`, plus the prebuilt `libdvgapp.a`), and, given a
//! crazyflie-firmware tree, builds `cf2.bin` with the app in it and checks
//! the image: the app layer enabled, `appMain` ours, the app task and the
//! glue's symbols present, the memory routines Rust's `core` calls linked,
//! the `dvg` log and param groups published, and flash and RAM within
//! budget.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::Command;

use miette::{IntoDiagnostic, WrapErr};

/// Flash the app (Rust, glue and blob) may take in the image.
const APP_FLASH_BUDGET: u64 = 256 * 1024;
/// RAM the app's statics may take (the task stack is counted apart).
const APP_RAM_BUDGET: u64 = 16 * 1024;
/// The Crazyflie 2.x's STM32F405 as the firmware's size check counts it.
const FLASH_BYTES: u64 = 1008 * 1024;
const RAM_BYTES: u64 = 128 * 1024;

/// Symbols the image must define, and why.
const REQUIRED: [(&str, &str); 9] = [
    ("appMain", "the app's entry (glue/app_main.c)"),
    ("dvgGlueStep", "the glue's loop body"),
    ("dvgGluePanic", "the panic path the Rust handler calls"),
    ("dvg_app_on_packet", "the Rust app"),
    ("dvg_app_tick", "the Rust app"),
    ("dvg_app_report", "the Rust app's signed report"),
    ("__aeabi_memcpy", "called by Rust's core"),
    ("__aeabi_memclr", "called by Rust's core"),
    ("__aeabi_memset", "called by Rust's core"),
];

/// What `dvgc firmware` was asked for.
pub(crate) struct Request {
    pub blob: PathBuf,
    pub out: PathBuf,
    pub dsp: bool,
    /// The repository's `firmware/` folder.
    pub source: PathBuf,
    /// A crazyflie-firmware tree to build `cf2.bin` against.
    pub crazyflie_firmware: Option<PathBuf>,
    pub agent: u8,
    pub speed: f32,
    pub height: f32,
    /// The team key file (`ID:HEX`); `None` builds the development key in.
    pub key_file: Option<PathBuf>,
    pub jobs: usize,
}

/// The files of `firmware/crazyflie-app` a shipped app folder holds.
const APP_FILES: [&str; 5] = [
    "Makefile",
    "Kbuild",
    "app-config",
    "include/dvg_app.h",
    "glue/app_main.c",
];

pub(crate) fn firmware(r: &Request) -> miette::Result<()> {
    let bytes = std::fs::read(&r.blob)
        .into_diagnostic()
        .wrap_err_with(|| format!("cannot read blob `{}`", r.blob.display()))?;
    let parsed = dvg_runtime::blob::Blob::parse(&bytes)
        .map_err(|e| miette::miette!("`{}` is not a valid blob: {e:?}", r.blob.display()))?;
    let agents = parsed.payload.agents;
    if r.agent >= agents {
        return Err(miette::miette!(
            help = format!("pass --agent 0..{}", agents - 1),
            "agent {} is not in the blob's team of {agents}",
            r.agent
        ));
    }
    if !(r.speed.is_finite() && r.speed > 0.0 && r.height.is_finite() && r.height > 0.0) {
        return Err(miette::miette!(
            help = "e.g. --speed 0.3 --height 0.5",
            "--speed and --height must be positive (m/s, m)"
        ));
    }
    // Checked before the slow builds start.
    let key_file = match &r.key_file {
        Some(path) => {
            let text = std::fs::read_to_string(path)
                .into_diagnostic()
                .wrap_err_with(|| format!("cannot read the key file `{}`", path.display()))?;
            let (id, _) = dvg_frame::auth::parse_key_text(&text).map_err(|e| {
                miette::miette!(
                    help = "`host-link keygen --out FILE` writes a fresh key file",
                    "`{}` is not a team key file: {e}",
                    path.display()
                )
            })?;
            println!("team key id {id} from {}", path.display());
            Some(std::fs::canonicalize(path).into_diagnostic()?)
        }
        None => {
            println!("warning: no --key-file: the development key (id 0, all zero) is built in; anyone with a Crazyradio can command this drone");
            None
        }
    };
    let base = match &r.crazyflie_firmware {
        Some(base) => Some(crazyflie_firmware_tree(base)?),
        None => None,
    };
    let blob = std::fs::canonicalize(&r.blob).into_diagnostic()?;
    let source = &r.source;
    if !source.join("crazyflie-app/Cargo.toml").exists() || !source.join("qemu/Cargo.toml").exists()
    {
        return Err(miette::miette!(
            help = "pass --source PATH/TO/dvg/firmware",
            "`{}` does not hold the firmware sources (crazyflie-app/ and qemu/)",
            source.display()
        ));
    }
    std::fs::create_dir_all(&r.out)
        .into_diagnostic()
        .wrap_err_with(|| format!("cannot create `{}`", r.out.display()))?;
    let build = |dir: &str| -> miette::Result<()> {
        let mut cmd = Command::new("cargo");
        cmd.current_dir(source.join(dir))
            .args(["build", "--release", "--target", "thumbv7em-none-eabihf"])
            .env("DVG_BLOB", &blob);
        match &key_file {
            Some(k) => cmd.env("DVG_KEY_FILE", k),
            None => cmd.env_remove("DVG_KEY_FILE"),
        };
        if r.dsp {
            cmd.args(["--features", "dsp"]);
        }
        run(&mut cmd, &format!("building firmware/{dir}"))
            .wrap_err("is the target installed? `rustup target add thumbv7em-none-eabihf`")
    };
    build("qemu")?;
    build("crazyflie-app")?;
    let release = "target/thumbv7em-none-eabihf/release";
    copy(
        &source.join(format!("qemu/{release}/dvg-firmware-qemu")),
        &r.out.join("dvg-firmware-qemu.elf"),
    )?;
    let app = r.out.join("crazyflie-app");
    for f in APP_FILES {
        copy(&source.join("crazyflie-app").join(f), &app.join(f))?;
    }
    // The Kbuild links this prebuilt library instead of building the crate.
    copy(
        &source.join(format!("crazyflie-app/{release}/libdvgapp.a")),
        &app.join("libdvgapp.a"),
    )?;
    println!(
        "wrote {}: dvg-firmware-qemu.elf (run it as in docs/firmware.md) and crazyflie-app/ (libdvgapp.a, dvg_app.h, glue, Kbuild; see docs/deploy.md), {} kernel",
        r.out.display(),
        if r.dsp { "DSP" } else { "portable" }
    );
    let Some(base) = base else {
        return Ok(());
    };
    let make = |args: &[String], what: &str| -> miette::Result<()> {
        let mut cmd = Command::new("make");
        cmd.arg("-C")
            .arg(&app)
            .arg(format!("CRAZYFLIE_BASE={}", base.display()))
            .args(args);
        run(&mut cmd, what)
    };
    let _ = std::fs::remove_dir_all(app.join("build"));
    make(&["cf2_defconfig".into()], "make cf2_defconfig")?;
    make(
        &[
            format!("-j{}", r.jobs.max(1)),
            format!(
                "EXTRA_CFLAGS=-DDVG_AGENT={} -DDVG_SPEED={:?}f -DDVG_HEIGHT={:?}f",
                r.agent, r.speed, r.height
            ),
        ],
        "building cf2.bin",
    )?;
    let build_dir = app.join("build");
    let report = check_image(
        &read(&build_dir.join(".config"))?,
        &read(&build_dir.join("cf2.map"))?,
        "crazyflie-app/built-in.o",
    )
    .map_err(|problems| {
        miette::miette!(
            "{} is not a working dvg firmware:\n  {}",
            build_dir.join("cf2.elf").display(),
            problems.join("\n  ")
        )
    })?;
    copy(&build_dir.join("cf2.bin"), &r.out.join("cf2.bin"))?;
    println!("wrote {}", r.out.join("cf2.bin").display());
    print!("{report}");
    Ok(())
}

/// `dir` canonicalised, when it is a crazyflie-firmware tree.
fn crazyflie_firmware_tree(dir: &Path) -> miette::Result<PathBuf> {
    let help = "point --crazyflie-firmware at a crazyflie-firmware checkout (scripts/test.sh unpacks the vendored one into target/crazyflie-firmware)";
    let base = std::fs::canonicalize(dir)
        .into_diagnostic()
        .wrap_err_with(|| format!("no crazyflie-firmware tree at `{}`", dir.display()))
        .map_err(|e| e.wrap_err(help))?;
    if !base.join("tools/make/oot.mk").exists() {
        return Err(miette::miette!(
            help = help,
            "`{}` is not a crazyflie-firmware tree: it has no tools/make/oot.mk",
            base.display()
        ));
    }
    Ok(base)
}

fn run(cmd: &mut Command, what: &str) -> miette::Result<()> {
    let status = cmd
        .status()
        .into_diagnostic()
        .wrap_err_with(|| format!("{what}: cannot start {:?}", cmd.get_program()))?;
    if !status.success() {
        return Err(miette::miette!("{what} failed ({status})"));
    }
    Ok(())
}

fn copy(from: &Path, to: &Path) -> miette::Result<()> {
    if let Some(d) = to.parent() {
        std::fs::create_dir_all(d).into_diagnostic()?;
    }
    std::fs::copy(from, to)
        .into_diagnostic()
        .wrap_err_with(|| format!("cannot copy `{}`", from.display()))
        .map(|_| ())
}

fn read(path: &Path) -> miette::Result<String> {
    std::fs::read_to_string(path)
        .into_diagnostic()
        .wrap_err_with(|| format!("cannot read `{}`", path.display()))
}

/// What a built image holds, as its linker map says.
#[derive(Debug, PartialEq)]
pub(crate) struct ImageReport {
    /// Bytes of flash and RAM the whole image uses.
    pub flash: u64,
    pub ram: u64,
    /// Bytes of flash (code, read-only data, initialised data) and RAM
    /// (data, bss) the app's object keeps after garbage collection.
    pub app_flash: u64,
    pub app_ram: u64,
    /// The app task's stack (the firmware allocates it).
    pub app_stack: u64,
    /// Where each required symbol is defined.
    pub symbols: Vec<(&'static str, String)>,
}

impl std::fmt::Display for ImageReport {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let pct = |a: u64, b: u64| a as f64 * 100.0 / b as f64;
        writeln!(
            f,
            "flash: image {} / {} B ({:.0} %), app {} B (budget {} B)",
            self.flash,
            FLASH_BYTES,
            pct(self.flash, FLASH_BYTES),
            self.app_flash,
            APP_FLASH_BUDGET
        )?;
        writeln!(
            f,
            "RAM: image {} / {} B ({:.0} %), app statics {} B (budget {} B), app task stack {} B",
            self.ram,
            RAM_BYTES,
            pct(self.ram, RAM_BYTES),
            self.app_ram,
            APP_RAM_BUDGET,
            self.app_stack
        )?;
        writeln!(
            f,
            "app layer enabled (CONFIG_APP_ENABLE=y), app task appTask present, log and param groups `dvg` published"
        )?;
        for (s, file) in &self.symbols {
            writeln!(f, "symbol {s}: defined in {file}")?;
        }
        Ok(())
    }
}

/// Checks a firmware build from its `.config` and linker map; `app` is the
/// tail of the app object's path. Returns every problem found.
pub(crate) fn check_image(config: &str, map: &str, app: &str) -> Result<ImageReport, Vec<String>> {
    let mut problems = Vec::new();
    if !config.lines().any(|l| l.trim() == "CONFIG_APP_ENABLE=y") {
        problems.push(
            "CONFIG_APP_ENABLE is not y: the app's config was not merged (the Makefile sets OOT_CONFIG to app-config)".to_string(),
        );
    }
    let m = Map::parse(map);
    let mut symbols = Vec::new();
    for (name, why) in REQUIRED {
        match m.definer.get(name) {
            Some(file) if name == "appMain" && !file.ends_with(app) => problems.push(format!(
                "appMain is defined in {file}, not by the app ({app})"
            )),
            Some(file) => symbols.push((name, file.clone())),
            None => problems.push(format!("{name} ({why}) is not in the image")),
        }
    }
    if !m.kept.iter().any(|s| s.name == ".text.appTask") {
        problems.push("the app task (appTask) is not in the image".into());
    }
    let in_app = |s: &&Section| s.file.ends_with(app);
    let app_sum = |outs: &[&str]| -> u64 {
        m.kept
            .iter()
            .filter(in_app)
            .filter(|s| outs.contains(&s.output.as_str()))
            .map(|s| s.size)
            .sum()
    };
    let total = |outs: &[&str]| -> u64 {
        outs.iter()
            .map(|o| m.outputs.get(*o).copied().unwrap_or(0))
            .sum()
    };
    let app_flash = app_sum(&[".text", ".data"]);
    let app_ram = app_sum(&[".data", ".bss"]);
    // As the firmware's own size check (tools/make/size.py) counts them.
    let flash = total(&[".text", ".data", ".ccmdata"]);
    let ram = total(&[".data", ".bss"]);
    let app_stack = m
        .kept
        .iter()
        .filter(|s| s.name == ".bss.osSys_appTaskStackBuffer")
        .map(|s| s.size)
        .sum();
    if app_flash == 0 {
        problems.push(format!("nothing of the app ({app}) is in the image"));
    }
    let limits = [
        (app_flash, APP_FLASH_BUDGET, "the app's flash"),
        (app_ram, APP_RAM_BUDGET, "the app's static RAM"),
        (flash, FLASH_BYTES, "the image's flash"),
        (ram, RAM_BYTES, "the image's RAM"),
    ];
    for (used, limit, what) in limits {
        if used > limit {
            problems.push(format!("{what} is {used} B, over its {limit} B"));
        }
    }
    // The counters and the resume switch a host reads and sets over the
    // radio: the firmware's LOG and PARAM tables hold them.
    for (section, what) in [
        (".log.dvg", "the `dvg` log group"),
        (".param.dvg", "the `dvg` parameter group"),
    ] {
        if !m
            .kept
            .iter()
            .any(|s| s.name == section && s.file.ends_with(app))
        {
            problems.push(format!("{what} ({section}) is not in the image"));
        }
    }
    if problems.is_empty() {
        Ok(ImageReport {
            flash,
            ram,
            app_flash,
            app_ram,
            app_stack,
            symbols,
        })
    } else {
        Err(problems)
    }
}

/// A kept input section of the memory map.
#[derive(Debug, PartialEq)]
struct Section {
    output: String,
    name: String,
    size: u64,
    file: String,
}

/// The parts of a GNU ld map (`-Map … --cref`) the check reads.
#[derive(Debug, Default)]
struct Map {
    /// Output section → size.
    outputs: BTreeMap<String, u64>,
    /// Input sections kept in the image.
    kept: Vec<Section>,
    /// Global symbol → the file that defines it (the cross-reference
    /// table's first file).
    definer: BTreeMap<String, String>,
}

fn hex(s: &str) -> Option<u64> {
    u64::from_str_radix(s.strip_prefix("0x")?, 16).ok()
}

impl Map {
    fn parse(text: &str) -> Map {
        let mut map = Map::default();
        let mut lines = text
            .lines()
            .skip_while(|l| !l.starts_with("Linker script and memory map"));
        let mut output = String::new();
        // An input section whose name filled its line: address, size and
        // file follow on the next line.
        let mut pending: Option<String> = None;
        for line in lines.by_ref() {
            if line.starts_with("Cross Reference Table") {
                break;
            }
            let fields: Vec<&str> = line.split_whitespace().collect();
            if !line.starts_with(' ') && line.starts_with('.') {
                output = fields[0].to_string();
                if let Some(size) = fields.get(2).and_then(|s| hex(s)) {
                    map.outputs.insert(output.clone(), size);
                }
                pending = None;
                continue;
            }
            let (name, rest) = match (pending.take(), fields.as_slice()) {
                (Some(name), [addr, size, file, ..]) if hex(addr).is_some() => {
                    (name, [*addr, *size, *file])
                }
                (_, [name, addr, size, file, ..]) if line.starts_with(" .") => {
                    (name.to_string(), [*addr, *size, *file])
                }
                (_, [name]) if line.starts_with(" .") => {
                    pending = Some(name.to_string());
                    continue;
                }
                _ => continue,
            };
            let (Some(addr), Some(size)) = (hex(rest[0]), hex(rest[1])) else {
                continue;
            };
            if addr != 0 && size != 0 {
                map.kept.push(Section {
                    output: output.clone(),
                    name,
                    size,
                    file: rest[2].to_string(),
                });
            }
        }
        for line in lines {
            if line.trim().is_empty() || line.starts_with("Symbol ") {
                continue;
            }
            if line.starts_with(' ') {
                continue; // a file that refers to `last`
            }
            let Some((name, file)) = line.trim_end().rsplit_once(char::is_whitespace) else {
                continue;
            };
            map.definer
                .entry(name.trim_end().to_string())
                .or_insert_with(|| file.to_string());
        }
        map
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A map cut down by hand from a real cf2.map: two output sections, a
    /// discarded section (before the memory map), a two-line input
    /// section, and the cross-reference table.
    const MAP: &str = "\
Discarded input sections

 .text.unused   0x00000000       0x40 /x/crazyflie-app/built-in.o

Linker script and memory map

.text           0x080041a0    0x5209c
 .text.appTask  0x0801f33c       0x14 src/built-in.o
 .text.appMain  0x080460f8       0x10 /x/crazyflie-app/built-in.o
 .text._RNvNtCs7_17compiler_builtins3mem6memcpy
                0x08045918      0x100 /x/crazyflie-app/built-in.o
.data           0x20000000     0x273c load address 0x08056244
 .data.APP      0x20002290       0x20 /x/crazyflie-app/built-in.o
.bss            0x20002740    0x16260 load address 0x08058980
 .bss.osSys_appTaskStackBuffer
                0x200084d4     0x1800 src/built-in.o
 .bss.stats     0x20009000        0x8 /x/crazyflie-app/built-in.o
.log            0x08056000       0x90
 .log.dvg       0x08056048       0x90 /x/crazyflie-app/built-in.o
.param          0x08053f00       0x3c
 .param.dvg     0x08053f90       0x3c /x/crazyflie-app/built-in.o

Cross Reference Table

Symbol                                            File
__aeabi_memclr                                    /x/crazyflie-app/built-in.o
__aeabi_memcpy                                    /x/crazyflie-app/built-in.o
                                                  src/built-in.o
__aeabi_memset                                    /x/crazyflie-app/built-in.o
appMain                                           /x/crazyflie-app/built-in.o
                                                  src/built-in.o
dvgGluePanic                                      /x/crazyflie-app/built-in.o
dvgGlueStep                                       /x/crazyflie-app/built-in.o
dvg_app_on_packet                                 /x/crazyflie-app/built-in.o
dvg_app_report                                    /x/crazyflie-app/built-in.o
dvg_app_tick                                      /x/crazyflie-app/built-in.o
";

    #[test]
    fn a_good_image_passes_with_the_sizes_summed_by_hand() {
        let r = check_image("CONFIG_APP_ENABLE=y\n", MAP, "crazyflie-app/built-in.o").unwrap();
        // app: .text 0x10 + 0x100, .data 0x20; .bss 0x8 (0x40 was discarded).
        assert_eq!(r.app_flash, 0x10 + 0x100 + 0x20);
        assert_eq!(r.app_ram, 0x20 + 0x8);
        assert_eq!(r.app_stack, 0x1800);
        assert_eq!(r.flash, 0x5209c + 0x273c);
        assert_eq!(r.ram, 0x273c + 0x16260);
        assert_eq!(r.symbols.len(), REQUIRED.len());
    }

    #[test]
    fn each_broken_build_is_named() {
        let no_app = check_image(
            "# CONFIG_APP_ENABLE is not set\n",
            MAP,
            "crazyflie-app/built-in.o",
        )
        .unwrap_err();
        assert!(no_app[0].contains("CONFIG_APP_ENABLE"), "{no_app:?}");
        let weak_main = MAP.replace(
            "appMain                                           /x/crazyflie-app/built-in.o",
            "appMain                                           app_api/built-in.o",
        );
        let e = check_image(
            "CONFIG_APP_ENABLE=y",
            &weak_main,
            "crazyflie-app/built-in.o",
        )
        .unwrap_err();
        assert!(
            e.iter()
                .any(|p| p.contains("appMain is defined in app_api")),
            "{e:?}"
        );
        let no_memclr = MAP.replace("__aeabi_memclr ", "__aeabi_memclr4");
        let e = check_image(
            "CONFIG_APP_ENABLE=y",
            &no_memclr,
            "crazyflie-app/built-in.o",
        )
        .unwrap_err();
        assert!(e.iter().any(|p| p.starts_with("__aeabi_memclr ")), "{e:?}");
        let no_task = MAP.replace(".text.appTask", ".text.other");
        let e =
            check_image("CONFIG_APP_ENABLE=y", &no_task, "crazyflie-app/built-in.o").unwrap_err();
        assert!(e.iter().any(|p| p.contains("appTask")), "{e:?}");
        let huge = MAP.replace("0x20002290       0x20", "0x20002290    0x10000");
        let e = check_image("CONFIG_APP_ENABLE=y", &huge, "crazyflie-app/built-in.o").unwrap_err();
        assert!(
            e.iter().any(|p| p.contains("the app's static RAM")),
            "{e:?}"
        );
        let no_log = MAP.replace(".log.dvg", ".log.other");
        let e =
            check_image("CONFIG_APP_ENABLE=y", &no_log, "crazyflie-app/built-in.o").unwrap_err();
        assert!(e.iter().any(|p| p.contains("`dvg` log group")), "{e:?}");
    }
}
