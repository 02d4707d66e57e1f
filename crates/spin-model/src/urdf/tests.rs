use super::*;

const TWO_LINK: &str = r#"<robot name="r">
  <link name="base"/>
  <link name="a"><inertial><mass value="1"/><inertia ixx="1" iyy="1" izz="1" ixy="0" ixz="0" iyz="0"/></inertial></link>
  <joint name="j" type="revolute">
<parent link="base"/><child link="a"/><axis xyz="0 0 1"/>
<limit lower="-1" upper="1" effort="1" velocity="1"/>
  </joint>
</robot>"#;

fn error_of(text: &str) -> String {
    Robot::from_urdf_str(text).unwrap_err().to_string()
}

#[test]
fn deep_nesting_is_refused_before_the_parser_recurses() {
    // 30 000 nested elements overflowed the stack in the XML parser (an abort).
    let deep = format!(
        "<robot name=\"r\"><link name=\"a\"/>{}{}</robot>",
        "<x>".repeat(30_000),
        "</x>".repeat(30_000)
    );
    let e = error_of(&deep);
    assert!(
        e.contains("nested 30001 deep") && e.contains("not a URDF"),
        "{e}"
    );
    // Comments, declarations, quoted '>' and self-closing tags do not count.
    let text = "<?xml version=\"1.0\"?><!-- <a><b> --><robot name=\"a>b\"><link name=\"x\"/><![CDATA[<c><d>]]></robot>";
    assert_eq!(xml_depth(text), 1);
    assert_eq!(xml_depth(TWO_LINK), 3);
}

#[test]
fn loads_a_valid_chain() {
    let r = Robot::from_urdf_str(TWO_LINK).unwrap();
    assert_eq!(r.dof(), 1);
    assert_eq!(r.links().len(), 2);
    assert_eq!(r.joints()[0].child_link, 1);
}

#[test]
fn zero_axis_is_an_error_with_its_line() {
    let e = error_of(&TWO_LINK.replace("0 0 1", "0 0 0"));
    assert!(
        e.contains("<string>:4:3: joint 'j' <axis>: the axis is zero"),
        "{e}"
    );
}

#[test]
fn unknown_links_are_named() {
    let e = error_of(&TWO_LINK.replace("<child link=\"a\"/>", "<child link=\"nope\"/>"));
    assert!(e.contains("unknown link 'nope'"), "{e}");
}

#[test]
fn several_roots_are_listed() {
    let e = error_of(&TWO_LINK.replace(
        "<link name=\"base\"/>",
        "<link name=\"base\"/><link name=\"stray\"/>",
    ));
    assert!(e.contains("several root links (base, stray)"), "{e}");
}

#[test]
fn cycles_are_found() {
    let cyc = TWO_LINK.replace(
        "</robot>",
        r#"<link name="b"/><link name="c"/>
        <joint name="x" type="fixed"><parent link="b"/><child link="c"/></joint>
        <joint name="y" type="fixed"><parent link="c"/><child link="b"/></joint></robot>"#,
    );
    let e = error_of(&cyc);
    assert!(e.contains("cycle"), "{e}");
}

#[test]
fn bad_inertias_are_rejected() {
    let huge = TWO_LINK.replace("<mass value=\"1\"/>", "<mass value=\"1e308\"/>");
    assert!(
        error_of(&huge).contains("beyond ±1e9"),
        "{}",
        error_of(&huge)
    );
    let axis = TWO_LINK.replace("0 0 1", "0 0 1e300");
    assert!(
        error_of(&axis).contains("joint 'j' <axis>"),
        "{}",
        error_of(&axis)
    );
    let neg = TWO_LINK.replace("<mass value=\"1\"/>", "<mass value=\"-1\"/>");
    assert!(error_of(&neg).contains("negative mass"));
    let npd = TWO_LINK.replace("ixx=\"1\"", "ixx=\"-1\"");
    assert!(error_of(&npd).contains("not positive semi-definite"));
    let tri = TWO_LINK.replace("izz=\"1\"", "izz=\"3\"");
    assert!(error_of(&tri).contains("triangle inequality"));
    let nan = TWO_LINK.replace("iyy=\"1\"", "iyy=\"nan\"");
    assert!(
        error_of(&nan).contains("is not finite"),
        "{}",
        error_of(&nan)
    );
}

#[test]
fn unsupported_and_malformed_input() {
    let fl = TWO_LINK.replace("type=\"revolute\"", "type=\"floating\"");
    assert!(error_of(&fl).contains("not supported"));
    assert!(error_of("<robot name='x'>").contains("not a valid URDF"));
    assert!(error_of("").contains("not a valid URDF"));
    let lim = TWO_LINK.replace("lower=\"-1\"", "lower=\"2\"");
    assert!(error_of(&lim).contains("not below upper limit"));
    let e = Robot::from_urdf_file("/nonexistent/robot.urdf")
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("/nonexistent/robot.urdf: cannot read the file"),
        "{e}"
    );
}

#[test]
fn mimic_must_follow_a_movable_joint() {
    let m = TWO_LINK.replace("</joint>", "<mimic joint=\"ghost\"/></joint>");
    assert!(error_of(&m).contains("unknown joint 'ghost'"));
}

#[test]
fn element_lookup_gives_line_and_column() {
    let text = "<robot>\n  <link name=\"a\"/>\n  <linker name=\"b\"/>\n   <link name='b'/>\n";
    assert_eq!(find_element(text, "link", "a", 0), Some((2, 3)));
    assert_eq!(find_element(text, "link", "b", 0), Some((4, 4)));
    assert_eq!(find_element(text, "link", "b", 1), None);
    assert_eq!(find_element(text, "joint", "a", 0), None);
}
