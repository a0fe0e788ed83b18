//! `geoloop new-scene (--part FILE.stl|FILE.obj | --sphere R | --cylinder-plate W,L,T,R |
//! --dome-plate W,L,T,RX,RY | --saddle-plate W,L,T,RX,RY) --path PATH.toml --out SCENE.toml
//! [--job JOB.toml] [--layout paper|front-side|ring3|ring4 | --cameras AZ:EL[:D],...] [--robot MODEL] [--at X,Y] [--heading DEG]
//! [--yaw DEG] [--laser-mount fixed|tool [--standoff MM]]`: a complete, commented scene and its job for
//! a part the user brings and the arm the user names, ready for `geoloop run SCENE.toml`
//! ([`crate::author`] composes them). The scene (`--out`) holds the twin's truth and
//! names the job; the job (`--job`, by default `jobs/` beside the scene with the same name)
//! holds all the planner may read. Both start with the command line that wrote them.

use std::path::PathBuf;

use anyhow::Context;

use crate::author::{
    AuthorOptions, CameraLayout, CameraPlacement, HeadMount, PartSource, write_scene,
};
use crate::scene::schema::{CylinderPlateFile, DoublePlateFile};

/// Arguments of `geoloop new-scene`.
#[derive(Debug, clap::Args)]
#[command(
    after_help = "Writes two files: the scene (--out, the twin's truth: part, table, true arm, cameras, laser) naming its job with `job = \"jobs/x.toml\"`, and the job (--job; default: jobs/ beside the scene, the same file name: --out scenes/x.toml writes scenes/x.toml and scenes/jobs/x.toml) with all the planner may read: the arm, the CAD path, the tool, the clicks, the regions, the calibration box, the lenses and outputs. The part is placed within the arm's reach: the shipped table (850 mm in front of the ArcMate 100iB) in proportion to the arm's reach."
)]
#[command(group(
    clap::ArgGroup::new("shape")
        .required(true)
        .args(["part", "sphere", "cylinder_plate", "dome_plate", "saddle_plate"])
))]
pub struct NewSceneArgs {
    /// The part as a mesh file (STL or OBJ, mm, z up).
    #[arg(long, value_name = "FILE.stl|FILE.obj")]
    pub part: Option<PathBuf>,
    /// A sphere of this radius, mm.
    #[arg(long, value_name = "R")]
    pub sphere: Option<f64>,
    /// A plate bent to a cylinder: width, length (arc), thickness and bend radius, mm.
    #[arg(long, value_name = "W,L,T,R", allow_hyphen_values = true)]
    pub cylinder_plate: Option<String>,
    /// A plate bent to a dome: width, length, thickness, radius along x and along y, mm.
    #[arg(long, value_name = "W,L,T,RX,RY", allow_hyphen_values = true)]
    pub dome_plate: Option<String>,
    /// A plate bent to a saddle: width, length, thickness, radius along x and along y, mm.
    #[arg(long, value_name = "W,L,T,RX,RY", allow_hyphen_values = true)]
    pub saddle_plate: Option<String>,
    /// The CAD path file (TOML, or a DXF drawing with one outline).
    #[arg(long, value_name = "PATH.toml|PATH.dxf")]
    pub path: PathBuf,
    /// Where to write the scene, the twin's truth (its folder is made if needed).
    #[arg(long, value_name = "SCENE.toml")]
    pub out: PathBuf,
    /// Where to write the job, what the planner may read (default: jobs/ beside the scene,
    /// the same file name: --out scenes/x.toml writes the job scenes/jobs/x.toml).
    #[arg(long, value_name = "JOB.toml")]
    pub job: Option<PathBuf>,
    /// The cameras: paper (the shipped scenes' two, either side), front-side (two, 90 degrees
    /// apart), ring3 (three around the part) or ring4 (four around it, at azimuths 45, 135, 225
    /// and 315 degrees). For an outline over 45 mm from its centre each camera is a 1280 x
    /// 1024 one moved out until the whole outline fits its frame.
    #[arg(long, default_value = "paper", conflicts_with = "cameras")]
    pub layout: String,
    /// Any camera placements instead of a layout, camera 0 first (the start pixels are in its
    /// picture): azimuth and elevation in degrees and optionally the distance in mm (default
    /// 1000) per camera, colon-separated, cameras comma-separated; azimuth 0 is the part's side
    /// away from the robot, positive towards world +y. Example: `--cameras -60:40,75:65:1200`.
    #[arg(long, value_name = "AZ:EL[:D],...", allow_hyphen_values = true)]
    pub cameras: Option<String>,
    /// The arm model: a built-in name (arcmate_100ib, m6ib, lrmate200id7l, m10ia, m20ia) or a
    /// URDF file; the twin simulates it and the part is placed within its reach.
    #[arg(long, value_name = "MODEL", default_value = "arcmate_100ib")]
    pub robot: String,
    /// The work point on the part, (x, y) in the part's own frame, mm (default: its highest
    /// point; the analytic shapes' top centre).
    #[arg(long, value_name = "X,Y", allow_hyphen_values = true)]
    pub at: Option<String>,
    /// The path's reference direction, degrees from the part's +x, counter-clockwise seen
    /// from above.
    #[arg(
        long,
        value_name = "DEG",
        default_value_t = 0.0,
        allow_negative_numbers = true
    )]
    pub heading: f64,
    /// The part's turn about the vertical on the table, degrees.
    #[arg(
        long,
        value_name = "DEG",
        default_value_t = 0.0,
        allow_negative_numbers = true
    )]
    pub yaw: f64,
    /// Where the laser head is: fixed (in the cell above the work point: one patch covers the
    /// path) or tool (carried by the arm beside the torch: the maneuver takes patches along
    /// the outline, for outlines larger than one patch).
    #[arg(long, value_name = "fixed|tool", default_value = "fixed")]
    pub laser_mount: String,
    /// With --laser-mount tool: the head's distance to the part along its beam at each patch,
    /// mm (default 350; the pitch makes a patch 90 mm wide there).
    #[arg(long, value_name = "MM")]
    pub standoff: Option<f64>,
}

/// The command line as the files record it: `geoloop` and the arguments, each quoted where
/// the shell would need it.
fn command_line() -> String {
    let quoted = |arg: String| {
        let plain = !arg.is_empty()
            && arg
                .chars()
                .all(|c| c.is_ascii_alphanumeric() || "-_./,:=+@%".contains(c));
        if plain {
            arg
        } else {
            format!("'{}'", arg.replace('\'', "'\\''"))
        }
    };
    std::iter::once("geoloop".to_string())
        .chain(std::env::args().skip(1).map(quoted))
        .collect::<Vec<_>>()
        .join(" ")
}

/// `N` comma-separated numbers of an option, or an error naming the option and what it takes.
fn numbers<const N: usize>(option: &str, text: &str, names: &str) -> anyhow::Result<[f64; N]> {
    let values: Vec<f64> = text
        .split(',')
        .map(|part| part.trim().parse::<f64>())
        .collect::<Result<_, _>>()
        .ok()
        .filter(|values: &Vec<f64>| values.iter().all(|v| v.is_finite()))
        .with_context(|| {
            format!("{option} {text:?}: accepted: {N} finite numbers {names} separated by commas")
        })?;
    values.try_into().map_err(|values: Vec<f64>| {
        anyhow::anyhow!(
            "{option} {text:?}: {} numbers given, accepted: {N} numbers {names} separated by commas",
            values.len()
        )
    })
}

/// The placements of `--cameras`, or an error naming the camera and what is accepted.
fn placements(text: &str) -> anyhow::Result<Vec<CameraPlacement>> {
    const ACCEPTED: &str = "AZ:EL or AZ:EL:D per camera (azimuth and elevation in degrees, distance in mm), cameras separated by commas";
    text.split(',')
        .enumerate()
        .map(|(camera, item)| {
            let values: Vec<f64> = item
                .split(':')
                .map(|v| v.trim().parse::<f64>())
                .collect::<Result<_, _>>()
                .ok()
                .filter(|v: &Vec<f64>| v.iter().all(|x| x.is_finite()))
                .with_context(|| {
                    format!("--cameras {text:?}: camera {camera} {item:?} is not numbers; accepted: {ACCEPTED}")
                })?;
            match values[..] {
                [azimuth_deg, elevation_deg] => Ok(CameraPlacement {
                    azimuth_deg,
                    elevation_deg,
                    distance_mm: 1000.0,
                }),
                [azimuth_deg, elevation_deg, distance_mm] => Ok(CameraPlacement {
                    azimuth_deg,
                    elevation_deg,
                    distance_mm,
                }),
                _ => anyhow::bail!(
                    "--cameras {text:?}: camera {camera} {item:?} has {} numbers; accepted: {ACCEPTED}",
                    values.len()
                ),
            }
        })
        .collect()
}

impl NewSceneArgs {
    /// The validated options.
    pub fn options(&self) -> anyhow::Result<AuthorOptions> {
        let part = if let Some(file) = &self.part {
            PartSource::Mesh { file: file.clone() }
        } else if let Some(radius_mm) = self.sphere {
            PartSource::Sphere { radius_mm }
        } else if let Some(text) = &self.cylinder_plate {
            let [width_mm, length_mm, thickness_mm, bend_radius_mm] =
                numbers("--cylinder-plate", text, "W,L,T,R (mm)")?;
            PartSource::CylinderPlate(CylinderPlateFile {
                width_mm,
                length_mm,
                thickness_mm,
                bend_radius_mm,
            })
        } else if let Some((option, text, dome)) = self
            .dome_plate
            .as_ref()
            .map(|t| ("--dome-plate", t, true))
            .or(self
                .saddle_plate
                .as_ref()
                .map(|t| ("--saddle-plate", t, false)))
        {
            let [width_mm, length_mm, thickness_mm, radius_x_mm, radius_y_mm] =
                numbers(option, text, "W,L,T,RX,RY (mm)")?;
            let plate = DoublePlateFile {
                width_mm,
                length_mm,
                thickness_mm,
                radius_x_mm,
                radius_y_mm,
            };
            if dome {
                PartSource::DomePlate(plate)
            } else {
                PartSource::SaddlePlate(plate)
            }
        } else {
            anyhow::bail!(
                "no part: give one of --part, --sphere, --cylinder-plate, --dome-plate, --saddle-plate"
            );
        };
        let mut options = AuthorOptions::new(part, &self.path, &self.out);
        if let Some(job) = &self.job {
            options.job_file = job.clone();
        }
        options.layout = match &self.cameras {
            Some(text) => CameraLayout::Custom(placements(text)?),
            None => CameraLayout::preset(&self.layout)?,
        };
        options.robot = self.robot.clone();
        options.work_point_in_part_mm = match &self.at {
            Some(text) => Some(numbers("--at", text, "X,Y (mm, the part's frame)")?),
            None => None,
        };
        options.heading_deg = self.heading;
        options.part_yaw_deg = self.yaw;
        options.laser_mount = HeadMount::named(&self.laser_mount)?;
        if let Some(standoff_mm) = self.standoff {
            if options.laser_mount != HeadMount::Tool {
                anyhow::bail!(
                    "--standoff {standoff_mm}: only a head on the arm has a standoff; accepted with --laser-mount tool"
                );
            }
            options.standoff_mm = standoff_mm;
        }
        Ok(options)
    }
}

/// Run `geoloop new-scene`.
pub fn run(args: &NewSceneArgs) -> anyhow::Result<()> {
    let mut options = args.options()?;
    options.command = Some(command_line());
    let authored =
        write_scene(&options).with_context(|| format!("new-scene {}", args.out.display()))?;
    println!(
        "wrote {} and its job {}",
        args.out.display(),
        authored.job_file.display()
    );
    println!("placed {}", authored.summary());
    for advice in &authored.notes.advice {
        println!("note: {advice}");
    }
    Ok(())
}
