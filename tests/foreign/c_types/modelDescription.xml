<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="2.0" modelName="CTypes" guid="{5d0c2f7e-8a41-4d3b-9b6e-c0c0c0c00001}"
  description="Test FMU in C: direct feedthrough of every FMI 2.0 type" generationTool="hand-written" numberOfEventIndicators="0">
  <CoSimulation modelIdentifier="c_types" canHandleVariableCommunicationStepSize="true" canGetAndSetFMUstate="false" canSerializeFMUstate="false">
    <SourceFiles><File name="c_types.c"/></SourceFiles>
  </CoSimulation>
  <TypeDefinitions>
    <SimpleType name="Option" description="Three choices for the Enumeration feedthrough">
      <Enumeration>
        <Item name="Option1" value="1" description="First"/>
        <Item name="Option2" value="2" description="Second"/>
        <Item name="Option3" value="3" description="Third"/>
      </Enumeration>
    </SimpleType>
  </TypeDefinitions>
  <LogCategories>
    <Category name="logStatusError" description="Errors, with their reason"/>
    <Category name="logStatusDiscard" description="Discarded calls"/>
  </LogCategories>
  <ModelVariables>
    <ScalarVariable name="real_in" valueReference="0" causality="input" variability="continuous" description="Real input"><Real start="0"/></ScalarVariable>
    <ScalarVariable name="int_in" valueReference="0" causality="input" variability="discrete" description="Integer input"><Integer start="0"/></ScalarVariable>
    <ScalarVariable name="bool_in" valueReference="0" causality="input" variability="discrete" description="Boolean input"><Boolean start="false"/></ScalarVariable>
    <ScalarVariable name="enum_in" valueReference="2" causality="input" variability="discrete" description="Enumeration input (Option1..3 = 1..3)"><Enumeration declaredType="Option" start="1"/></ScalarVariable>
    <ScalarVariable name="string_in" valueReference="0" causality="input" variability="discrete" description="String input"><String start=""/></ScalarVariable>
    <ScalarVariable name="real_out" valueReference="1" causality="output" variability="continuous" initial="calculated" description="gain * real_in"><Real/></ScalarVariable>
    <ScalarVariable name="int_out" valueReference="1" causality="output" variability="discrete" initial="calculated" description="int_in"><Integer/></ScalarVariable>
    <ScalarVariable name="bool_out" valueReference="1" causality="output" variability="discrete" initial="calculated" description="bool_in"><Boolean/></ScalarVariable>
    <ScalarVariable name="enum_out" valueReference="3" causality="output" variability="discrete" initial="calculated" description="enum_in"><Enumeration declaredType="Option"/></ScalarVariable>
    <ScalarVariable name="string_out" valueReference="1" causality="output" variability="discrete" initial="calculated" description="string_in"><String/></ScalarVariable>
    <ScalarVariable name="gain" valueReference="2" causality="parameter" variability="fixed" description="real_out = gain * real_in"><Real start="1.0"/></ScalarVariable>
    <ScalarVariable name="count" valueReference="3" causality="output" variability="discrete" initial="calculated" description="Number of completed doSteps"><Real/></ScalarVariable>
  </ModelVariables>
  <ModelStructure>
    <Outputs>
      <Unknown index="6" dependencies="1" dependenciesKind="dependent"/>
      <Unknown index="7" dependencies="2" dependenciesKind="dependent"/>
      <Unknown index="8" dependencies="3" dependenciesKind="dependent"/>
      <Unknown index="9" dependencies="4" dependenciesKind="dependent"/>
      <Unknown index="10" dependencies="5" dependenciesKind="dependent"/>
      <Unknown index="12" dependencies=""/>
    </Outputs>
    <InitialUnknowns>
      <Unknown index="6" dependencies="1 11"/>
      <Unknown index="7" dependencies="2"/>
      <Unknown index="8" dependencies="3"/>
      <Unknown index="9" dependencies="4"/>
      <Unknown index="10" dependencies="5"/>
      <Unknown index="12" dependencies=""/>
    </InitialUnknowns>
  </ModelStructure>
</fmiModelDescription>
