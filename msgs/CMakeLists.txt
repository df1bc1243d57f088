cmake_minimum_required(VERSION 3.16)
project(grasp_msgs)

find_package(ament_cmake REQUIRED)
find_package(rosidl_default_generators REQUIRED)
set(GRASP_MSGS_DEPS builtin_interfaces std_msgs geometry_msgs sensor_msgs trajectory_msgs action_msgs
  unique_identifier_msgs)
foreach(dep ${GRASP_MSGS_DEPS})
  find_package(${dep} REQUIRED)
endforeach()

# The ROS wheels' exported Python-generator targets name include folders of the
# machine that built them (/opt/python/...); point them at this venv's Python and
# NumPy headers instead, or CMake refuses the missing paths.
find_package(Python3 REQUIRED COMPONENTS Interpreter Development NumPy)
foreach(dep ${GRASP_MSGS_DEPS} service_msgs type_description_interfaces)
  if(TARGET ${dep}::${dep}__rosidl_generator_py)
    set_target_properties(${dep}::${dep}__rosidl_generator_py PROPERTIES
      INTERFACE_INCLUDE_DIRECTORIES "${Python3_INCLUDE_DIRS};${Python3_NumPy_INCLUDE_DIRS}")
  endif()
endforeach()

rosidl_generate_interfaces(${PROJECT_NAME}
  "msg/ContactCandidate.msg"
  "msg/GraspResult.msg"
  "msg/ResultCode.msg"
  "msg/StageRejection.msg"
  "srv/CheckState.srv"
  "srv/PlanApproach.srv"
  "srv/PlanArmPath.srv"
  "srv/PlanGrasp.srv"
  "srv/SynthesizeContacts.srv"
  "srv/WristFeasibility.srv"
  "action/PlanGrasp.action"
  DEPENDENCIES ${GRASP_MSGS_DEPS}
)

ament_export_dependencies(rosidl_default_runtime)
ament_package()
